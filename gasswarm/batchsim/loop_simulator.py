"""LoopSimulator: the batch simulator's model written as a plain per-robot Python loop.

The reference that BatchSimulator is checked against (same seeds, same trajectories) and
measured against (bench/sim_throughput.py). Each robot is sensed, decided (through the scalar
`Controller.decide`, with a SensorFrame and a VehicleState, as in the live bridge) and moved
one at a time.
"""

from __future__ import annotations

import math

import numpy as np

from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.batchsim.simulator import BatchSimulator


class LoopSimulator(BatchSimulator):
    """Same constructor and state as BatchSimulator; sense, ranging and step loop over robots."""

    def sense(self) -> np.ndarray:
        noise = self.rng.normal(0.0, self.noise_sigma, size=(self.n_envs, self.n_robots, self._n_sensors())) \
            if self.noise_sigma > 0 else None
        values = np.zeros((self.n_envs, self.n_robots, self._n_sensors()))
        for e in range(self.n_envs):
            for i in range(self.n_robots):
                pts = self.pos[e, i] + self._layout(e, i) - self.offsets[e]
                values[e, i] = self.plume.concentration(pts)
                if noise is not None:
                    values[e, i] = values[e, i] + noise[e, i]
        return values

    def _n_sensors(self) -> int:
        return self.sensors.shape[-2]

    def _layout(self, e: int, i: int) -> np.ndarray:
        return self.sensors if self.sensors.ndim == 2 else self.sensors[e, i]

    def ranging(self):
        d_min = np.full((self.n_envs, self.n_robots), self.ranging_max_m)
        theta = np.zeros((self.n_envs, self.n_robots))
        r = self.robot_radius_m
        for e in range(self.n_envs):
            for i in range(self.n_robots):
                best, bearing = math.inf, 0.0
                px, py = self.pos[e, i]
                for on, oe, orad in self.obstacles[e]:
                    if orad <= 0:
                        continue
                    gap = math.hypot(on - px, oe - py) - orad - r
                    if gap < best:
                        best, bearing = gap, math.atan2(oe - py, on - px)
                for j in range(self.n_robots):
                    if j != i:
                        qn, qe = self.pos[e, j]
                        gap = math.hypot(qn - px, qe - py) - 2 * r
                        if gap < best:
                            best, bearing = gap, math.atan2(qe - py, qn - px)
                if best < self.ranging_max_m:
                    d_min[e, i], theta[e, i] = max(best, 0.0), bearing
        return d_min, theta

    def step(self, vel_ne_mps):
        from gasswarm.batchsim.simulator import StepResult

        shape = (self.n_envs, self.n_robots)
        hit_o, hit_r, left = np.zeros(shape, bool), np.zeros(shape, bool), np.zeros(shape, bool)
        proposed = self.pos + self.displacement(vel_ne_mps)  # the response, as the batch flies it
        r = self.robot_radius_m
        for e in range(self.n_envs):
            for i in range(self.n_robots):
                if not self.active[e, i]:
                    continue
                pn, pe = proposed[e, i]
                for on, oe, orad in self.obstacles[e]:
                    if orad > 0 and math.hypot(pn - on, pe - oe) < orad + r:
                        hit_o[e, i] = True
                for j in range(self.n_robots):
                    if j != i:
                        for qn, qe in (proposed[e, j], self.pos[e, j]):
                            if math.hypot(pn - qn, pe - qe) < 2 * r:
                                hit_r[e, i] = True
                if self.map_bounds_m is not None:
                    n0, n1, e0, e1 = self.map_bounds_m
                    left[e, i] = pn < n0 + r or pn > n1 - r or pe < e0 + r or pe > e1 - r
        collided = (hit_o | hit_r | left) & self.active
        moved = self.active & ~collided
        for e in range(self.n_envs):
            for i in range(self.n_robots):
                if moved[e, i]:
                    self.pos[e, i] = proposed[e, i]
        self._stop(~moved)
        self.time_s += self.dt_s
        return StepResult(moved, collided, hit_o & self.active, hit_r & self.active, left & self.active)


def loop_rollout(sim: LoopSimulator, controllers: list[list], steps: int):
    """Fly controllers[e][i] (scalar decide) for `steps`; returns the (T + 1, E, R, 2) trajectory."""
    traj = [sim.pos.copy()]
    for _ in range(steps):
        values = sim.sense()
        vel = np.zeros_like(sim.pos)
        for e in range(sim.n_envs):
            for i in range(sim.n_robots):
                geometry = SensorGeometry(sim._layout(e, i))
                frame = SensorFrame(sim.time_s, values[e, i], values[e, i], np.ones(values.shape[-1], bool), geometry)
                state = VehicleState(sim.time_s, np.array([*sim.pos[e, i], 0.0]), np.array([*sim.vel[e, i], 0.0]),
                                     0.0, 0.0, True, "SIM")
                cmd = controllers[e][i].decide(frame, state)
                vel[e, i] = cmd.vel_ne_mps
        sim.step(vel)
        sim.plume.advance(sim.dt_s)
        traj.append(sim.pos.copy())
    return np.stack(traj)

"""SourceEstimatorController: estimate where the source is from every reading taken along the
path, and fly there.

What a real drone has beyond one frame of readings: its own position (telemetry) and the
history of its readings. Each reading is turned into a sensor-to-source distance by the Eq. 2
calibration; all of them, taken at known positions along the path, pin the source down by
nonlinear least squares (range-only localisation):

    x_hat = argmin_x  sum_h  w_h (|p_h - x| - d_h)^2

with p_h the centroid of the valid sensors at tick h, d_h their mean distance and w_h their
count. Damped Gauss-Newton, warm-started from the last estimate and also from its mirror image
across the path (a straight path cannot tell a source from its reflection) and from the
vector-sum heading; the lowest cost wins. The vehicle flies to the estimate, arriving rather
than overshooting, and turning towards it is what breaks the mirror ambiguity.

Requires a calibrated, steady field (Eq. 2); it is the wrong tool for intermittent plumes.
One instance serves either one vehicle (`decide`) or one batch (`decide_batch`).
"""

from __future__ import annotations

import numpy as np

from gasswarm.core.calibration import Eq2Calibration
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.controllers.base import Controller
from gasswarm.core.batch import BatchCommand, BatchObservation
from gasswarm.core.command import Command
from gasswarm.controllers.stopping import StoppingRule
from gasswarm.controllers.vector_sum import masked_vector_sum


DEFAULT_SPEED_MPS = 1.5  # the one default of each: config takes them from here
DEFAULT_ARRIVE_M = 0.2


class SourceEstimatorController(Controller):
    def __init__(self, calibration: Eq2Calibration, speed_mps: float = DEFAULT_SPEED_MPS, history: int = 400,
                 iterations: int = 6, damping: float = 1e-3, arrive_m: float = DEFAULT_ARRIVE_M,
                 approach_gain_per_s: float | None = None, first_dt_s: float = 0.1, geometry: SensorGeometry | None = None, stopping: StoppingRule | None = None) -> None:
        if speed_mps <= 0 or history < 2 or iterations < 1:
            raise ValueError(f"need speed_mps > 0, history >= 2, iterations >= 1; got {speed_mps}, {history}, {iterations}")
        self.calibration = calibration
        self.speed_mps = float(speed_mps)
        self.history = int(history)
        self.iterations = int(iterations)
        self.damping = float(damping)
        self.arrive_m = float(arrive_m)
        # None: arrive in one tick (kinematic robots); a real vehicle with a velocity lag wants
        # a gentler approach, e.g. 1 /s
        self.approach_gain_per_s = approach_gain_per_s
        self.first_dt_s = float(first_dt_s)  # decide(): the tick length before two frames give one
        self.geometry = geometry  # for decide(): the array's body-frame layout
        self.stopping = stopping
        self.reset()

    def reset(self) -> None:
        self._shape: tuple[int, int] | None = None
        self._last_time_s: float | None = None
        self._arrived_ticks = 0

    def _allocate(self, shape: tuple[int, int]) -> None:
        self._shape = shape
        self.hist_p = np.zeros((*shape, self.history, 2))
        self.hist_d = np.zeros((*shape, self.history))
        self.hist_w = np.zeros((*shape, self.history))
        self.count = 0
        self.estimate = np.zeros((*shape, 2))
        self.has_estimate = np.zeros(shape, dtype=bool)

    # ------------------------------------------------------------------ estimation
    def _filled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = min(self.count, self.history)
        return self.hist_p[..., :n, :], self.hist_d[..., :n], self.hist_w[..., :n]

    def _cost(self, x: np.ndarray) -> np.ndarray:
        p, d, w = self._filled()
        r = np.linalg.norm(p - x[..., None, :], axis=-1) - d
        return (w * r * r).sum(axis=-1)

    def _gauss_newton(self, x: np.ndarray) -> np.ndarray:
        """Damped Gauss-Newton on the 2-D source position, the 2 x 2 normal equations solved in
        closed form for every robot at once."""
        p, d, w = self._filled()
        for _ in range(self.iterations):
            dx = x[..., None, 0] - p[..., 0]
            dy = x[..., None, 1] - p[..., 1]
            dist = np.maximum(np.hypot(dx, dy), 1e-6)
            jx, jy, r = dx / dist, dy / dist, dist - d
            a00, a01, a11 = (w * jx * jx).sum(-1), (w * jx * jy).sum(-1), (w * jy * jy).sum(-1)
            g0, g1 = (w * jx * r).sum(-1), (w * jy * r).sum(-1)
            lam = self.damping * (a00 + a11) + 1e-9
            a00, a11 = a00 + lam, a11 + lam
            det = a00 * a11 - a01 * a01
            x = x - np.stack([(a11 * g0 - a01 * g1) / det, (a00 * g1 - a01 * g0) / det], axis=-1)
        return x

    def _mirror(self, x: np.ndarray) -> np.ndarray:
        """x reflected across the line from the oldest to the newest measurement point."""
        n = min(self.count, self.history)
        a = self.hist_p[..., (self.count - n) % self.history, :]
        b = self.hist_p[..., (self.count - 1) % self.history, :]
        u = b - a
        length = np.linalg.norm(u, axis=-1, keepdims=True)
        u = np.where(length > 1e-6, u / np.maximum(length, 1e-12), np.array([1.0, 0.0]))
        rel = x - a
        along = (rel * u).sum(axis=-1, keepdims=True) * u
        return a + 2 * along - rel

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        shape = obs.values.shape[:2]
        if self._shape != shape:
            self._allocate(shape)
        d = self.calibration.distance(obs.values) if obs.distances_m is None else np.nan_to_num(obs.distances_m, nan=-1.0)
        # a clipped reading (at or beyond the fit's ends) says little: leave it out
        w = obs.valid & (d > 1e-6) & (d < self.calibration.beta - 1e-6)
        n = w.sum(axis=-1)
        centroid = obs.pos_ne_m + (w[..., None] * obs.basis_ned_m).sum(axis=-2) / np.maximum(n, 1)[..., None]
        mean_d = (w * d).sum(axis=-1) / np.maximum(n, 1)
        slot = self.count % self.history
        self.hist_p[..., slot, :] = centroid
        self.hist_d[..., slot] = mean_d
        self.hist_w[..., slot] = n
        self.count += 1

        m, _ = masked_vector_sum(obs.values, obs.valid, obs.basis_ned_m)
        norm = np.linalg.norm(m, axis=-1, keepdims=True)
        heading = np.where(norm > 0, m / np.maximum(norm, 1e-12), np.array([1.0, 0.0]))
        from_heading = centroid + mean_d[..., None] * heading
        seen = self.hist_w.sum(axis=-1) > 0
        start = np.where(self.has_estimate[..., None], self.estimate, from_heading)
        candidates = [start, self._mirror(start), from_heading]
        fitted = [self._gauss_newton(c) for c in candidates]
        costs = np.stack([self._cost(x) for x in fitted])
        best = np.take_along_axis(np.stack(fitted), np.argmin(costs, axis=0)[None, ..., None], axis=0)[0]
        self.estimate = np.where(seen[..., None], best, self.estimate)
        self.has_estimate |= seen

        to = self.estimate - obs.pos_ne_m
        dist = np.linalg.norm(to, axis=-1)
        hold = ~self.has_estimate | (dist <= self.arrive_m)
        gain = 1.0 / obs.dt_s if self.approach_gain_per_s is None else self.approach_gain_per_s
        speed = np.minimum(self.speed_mps, gain * dist)  # arrive, don't overshoot
        vel = np.where(hold[..., None], 0.0, to / np.maximum(dist, 1e-12)[..., None] * speed[..., None])
        return BatchCommand(vel, hold)

    # ------------------------------------------------------------------ one vehicle
    def decide(self, frame: SensorFrame, state: VehicleState) -> Command:
        geometry = self.geometry or frame.geometry
        dt = self.first_dt_s if self._last_time_s is None else max(frame.time_s - self._last_time_s, 1e-3)
        self._last_time_s = frame.time_s
        obs = BatchObservation(frame.values[None, None], frame.valid[None, None],
                               geometry.rotate_to_ned(state.yaw_rad)[None, None], state.pos_ne_m[None, None], dt,
                               None if frame.distance_m is None else frame.distance_m[None, None])
        cmd = self.decide_batch(obs)
        est = self.estimate[0, 0]
        if self.stopping is not None:
            outcome = self.stopping.update(frame.time_s, frame.mean_valid())
            if outcome is not None:
                return Command.stop(f"stopping rule: {outcome}", done=True, outcome=outcome)
        if cmd.hold[0, 0]:
            if self.has_estimate[0, 0]:
                self._arrived_ticks += 1
                if self._arrived_ticks >= 3:
                    return Command.stop(f"at the estimated source ({est[0]:.1f}, {est[1]:.1f})", done=True,
                                        outcome="source_found")
                return Command.stop("at the estimated source")
            return Command.stop("no usable reading yet")
        self._arrived_ticks = 0
        v = cmd.vel_ne_mps[0, 0]
        return Command(vel_ne_mps=(float(v[0]), float(v[1])), reason=f"to estimate ({est[0]:.1f}, {est[1]:.1f})")

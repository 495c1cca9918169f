"""OneAtATime: a controller that has only decide() (a plugin's, usually) flown in the batch
simulators, which ask decide_batch() for E episodes x R robots at once.

One instance per robot, each given its own frame and state built from the batch observation:
slower than a controller's own decide_batch, and the same decisions. In the simulators a robot
flies in the plume's plane: pos_ned_m has down 0, alt_rel_m is 0, and it is armed in GUIDED.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from gasswarm.controllers.base import Controller
from gasswarm.core.batch import BatchCommand, BatchObservation
from gasswarm.core.rotation import body_to_ne
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.core.vehicle_state import VehicleState


class OneAtATime:
    """decide_batch over one controller per robot. `make(geometry)` builds one; the geometry is
    the robot's own layout in the body frame (random formations differ per robot)."""

    batched = False  # the experiments say so in their output

    def __init__(self, make: Callable[[SensorGeometry], Controller]) -> None:
        self.make = make
        self._robots: list[list[Controller]] | None = None
        self._done: np.ndarray | None = None
        self._t = 0.0

    @property
    def listens(self) -> bool:
        return bool(self._robots and getattr(self._robots[0][0], "listens", False))

    def reset(self) -> None:
        self._robots, self._done, self._t = None, None, 0.0

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        E, R = obs.values.shape[:2]
        yaw = np.zeros((E, R)) if obs.yaw_rad is None else np.asarray(obs.yaw_rad, dtype=float)
        if self._robots is None or len(self._robots) != E or len(self._robots[0]) != R:
            self._geometry = [[SensorGeometry(body_to_ne(obs.basis_ned_m[e, r], -yaw[e, r])) for r in range(R)]
                              for e in range(E)]
            self._robots = [[self.make(g) for g in row] for row in self._geometry]
            self._done, self._t = np.zeros((E, R), dtype=bool), 0.0
        self._t += obs.dt_s
        vel, hold = np.zeros((E, R, 2)), np.ones((E, R), dtype=bool)
        for e in range(E):
            for r in range(R):
                if self._done[e, r]:
                    continue
                ctl = self._robots[e][r]
                if obs.shared is not None and getattr(ctl, "listens", False):
                    for j in np.flatnonzero(obs.shared.fresh[e, r]):
                        ctl.hear(int(j), obs.shared.pos_ne_m[e, r, j], float(obs.shared.value[e, r, j]))
                cmd = ctl.decide(self._frame(obs, e, r), self._state(obs, e, r, yaw[e, r]))
                self._done[e, r] = cmd.done
                if not (cmd.hold or cmd.done) and np.all(np.isfinite(cmd.vel_ne_mps)):
                    vel[e, r], hold[e, r] = cmd.vel_ne_mps, False
        return BatchCommand(vel, hold)

    def _frame(self, obs: BatchObservation, e: int, r: int) -> SensorFrame:
        values = obs.values[e, r]
        return SensorFrame(time_s=self._t, raw=values, values=values, valid=obs.valid[e, r],
                           geometry=self._geometry[e][r],
                           distance_m=None if obs.distances_m is None else obs.distances_m[e, r],
                           wind_ne_mps=None if obs.wind_ne_mps is None else obs.wind_ne_mps[e, r])

    def _state(self, obs: BatchObservation, e: int, r: int, yaw: float) -> VehicleState:
        vel = np.zeros(2) if obs.vel_ne_mps is None else obs.vel_ne_mps[e, r]
        return VehicleState(time_s=self._t, pos_ned_m=np.array([*obs.pos_ne_m[e, r], 0.0]),
                            vel_ned_mps=np.array([*vel, 0.0]), alt_rel_m=0.0, yaw_rad=float(yaw), armed=True,
                            mode="GUIDED")


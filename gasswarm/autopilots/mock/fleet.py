"""MockFleet: every vehicle of one MockAutopilot moved together, on one grid of physics steps.

Each vehicle's mode decides its command in Python (a few microseconds), then one FleetDynamics
step moves all of them, then each sends what is due. Stepped on every loop pass of the mock's
socket loop (~500 a second), one vehicle at a time, 100 vehicles filled a core; on a fixed grid
of PHYSICS_STEP_S the work no longer follows the loop's pace, and the dynamics are one numpy
step for the whole swarm.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from gasswarm.autopilots.dynamics import FleetDynamics
from gasswarm.autopilots.mock.motion import PHYSICS_STEP_S
from gasswarm.autopilots.mock.vehicle import MockVehicle


class MockFleet:
    def __init__(self, dynamics: FleetDynamics, vehicles: list[MockVehicle], start_s: float = 0.0) -> None:
        if len(vehicles) != dynamics.n:
            raise ValueError(f"{len(vehicles)} vehicles for a fleet of {dynamics.n}")
        self.dynamics, self.vehicles = dynamics, vehicles
        self.last_step_s = start_s
        self.late_steps = 0  # steps taken late, to catch up with the clock (a loaded machine)
        self._cmd = np.zeros((dynamics.n, 3))

    def due(self, now_s: float) -> bool:
        return now_s >= self.last_step_s + PHYSICS_STEP_S

    def step(self, now_s: float, after_step: Callable[[float], None] | None = None) -> None:
        """Every step of the grid up to `now_s` (a loop that fell behind catches up), then every
        vehicle's messages due, stamped with the step's time: the position they carry is the
        step's (at most PHYSICS_STEP_S before `now_s`). `after_step(t)`: after every step (the
        mock's ground truth sees each one, a catch-up's too). The steps that had to catch up
        are counted in `late_steps`."""
        if not self.due(now_s):
            return
        while self.last_step_s + PHYSICS_STEP_S <= now_s:
            t = self.last_step_s + PHYSICS_STEP_S
            for i, v in enumerate(self.vehicles):
                self._cmd[i] = v.velocity_command(t)
            self.dynamics.step(self._cmd, PHYSICS_STEP_S)
            for v in self.vehicles:
                v.after_move(PHYSICS_STEP_S, t)
                v.last_step_s = t
            self.last_step_s = t
            if after_step is not None:
                after_step(t)
            if self.last_step_s + PHYSICS_STEP_S <= now_s:
                self.late_steps += 1
        for v in self.vehicles:
            v.emit(self.last_step_s)

    def positions_ne_m(self, offsets_ned_m: np.ndarray) -> np.ndarray:
        """(N, 2): every vehicle's position in the shared frame (its home's offset added)."""
        return (offsets_ned_m + self.dynamics.pos_ned_m)[:, :2]

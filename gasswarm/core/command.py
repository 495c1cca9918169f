"""Command: what a controller asks the vehicle to do for one tick."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Command:
    """Desired horizontal velocity in the local NED frame (m/s); the altitude is held by
    the bridge's guidance loop (bridge/guidance.py), not by the controller.

    hold: stop and hover here this tick. done: the controller has finished (its stopping rule
    fired); `outcome` names why, e.g. 'source_found' or 'no_progress'. reason: short text for
    the operator.
    """

    vel_ne_mps: tuple[float, float] = (0.0, 0.0)
    hold: bool = False
    done: bool = False
    outcome: str = ""
    reason: str = ""

    @classmethod
    def stop(cls, reason: str, done: bool = False, outcome: str = "") -> "Command":
        return cls(hold=True, done=done, outcome=outcome, reason=reason)

    @property
    def speed_mps(self) -> float:
        return float(np.hypot(*self.vel_ne_mps))

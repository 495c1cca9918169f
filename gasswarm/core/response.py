"""How a multirotor's horizontal velocity follows its velocity setpoint: the one response model.

After a dead time `dead_s`, dv/dt = (v_cmd - v) / tau_s, at most `max_accel_mps2`, the
acceleration changing at most `max_jerk_mps3`. Fitted per autopilot against its SITL through
the bridge (bench/mock_vs_sitl.py --fit: command logged -> GLOBAL_POSITION_INT velocity back, a
least-squares grid over three vector-sum flights). The mock autopilot flies it
(autopilots/dynamics.py), the batch simulator flies it (batchsim/simulator.py), and vector-sum's
predictor looks ahead with it (controllers/vector_sum.py): one model, not three.

`VelocityResponse` steps any number of vehicles at once (arrays (..., 2)), so one vehicle in the
mock and ten thousand in the batch simulator run the same arithmetic.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ResponseModel:
    tau_s: float = 0.3
    max_accel_mps2: float = 4.0
    max_jerk_mps3: float | None = None
    dead_s: float = 0.0


# ArduCopter 4.7: 2.5 m/s^2 and 5 m/s^3 are its WPNAV_ACCEL / PSC_JERK_XY defaults (residual
# 0.13 m/s rms). PX4 SIH: slow first order, no limit binding (residual 0.2 m/s rms).
ARDUCOPTER_SITL = ResponseModel(tau_s=0.5, max_accel_mps2=2.5, max_jerk_mps3=5.0, dead_s=0.1)
PX4_SIH = ResponseModel(tau_s=1.4, max_accel_mps2=3.0, max_jerk_mps3=None, dead_s=0.05)
IDEAL = ResponseModel()  # the mock before calibration: quick, no dead time
RESPONSES = {"ardupilot": ARDUCOPTER_SITL, "px4": PX4_SIH, "ideal": IDEAL}


class VelocityResponse:
    """The horizontal velocity of `shape` vehicles following their setpoints by `model`."""

    def __init__(self, model: ResponseModel, shape: tuple[int, ...] = ()) -> None:
        self.model = model
        self.vel = np.zeros((*shape, 2))
        self.accel = np.zeros((*shape, 2))
        self._queue: deque = deque()  # (time it takes effect, command) within the dead time
        self._current = np.zeros((*shape, 2))  # the command in effect
        self._t = 0.0

    def hold(self, where: np.ndarray | None = None) -> None:
        """Stop (on the ground): no velocity, no acceleration, nothing queued; `where` (bool
        (...)) for some of them only."""
        if where is None:
            self.vel[...] = 0.0
            self.accel[...] = 0.0
            self._current[...] = 0.0
            self._queue.clear()
            return
        w = np.asarray(where, dtype=bool)[..., None]
        self.vel = np.where(w, 0.0, self.vel)
        self.accel = np.where(w, 0.0, self.accel)
        self._current = np.where(w, 0.0, self._current)
        self._queue = deque((t, np.where(w, 0.0, c)) for t, c in self._queue)

    def idle(self, dt_s: float) -> None:
        """dt_s on the ground: held, nothing queued for when it lifts off."""
        self.hold()
        self._t += dt_s

    def delayed(self, cmd: np.ndarray, dt_s: float) -> np.ndarray:
        """The command as it was dead_s ago (this one queued)."""
        self._t += dt_s
        if self.model.dead_s <= 0:
            self._current = np.asarray(cmd, dtype=float)
            return self._current
        self._queue.append((self._t + self.model.dead_s, np.array(cmd, dtype=float)))
        while self._queue and self._queue[0][0] <= self._t + 1e-9:
            self._current = self._queue.popleft()[1]
        return self._current

    def step(self, cmd_ne_mps: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance by dt_s towards cmd (..., 2); returns the new velocity (..., 2)."""
        m = self.model
        target = self.delayed(cmd_ne_mps, dt_s)
        accel = (target - self.vel) / max(m.tau_s, dt_s)
        size = np.hypot(accel[..., 0], accel[..., 1])[..., None]
        accel = np.where(size > m.max_accel_mps2, accel * (m.max_accel_mps2 / np.maximum(size, 1e-12)), accel)
        if m.max_jerk_mps3 is not None:
            change = accel - self.accel
            n = np.hypot(change[..., 0], change[..., 1])[..., None]
            limit = m.max_jerk_mps3 * dt_s
            accel = np.where(n > limit, self.accel + change * (limit / np.maximum(n, 1e-12)), accel)
        self.accel = accel
        self.vel = self.vel + accel * dt_s
        return self.vel


def predicted_displacement(vel_ne_mps: np.ndarray, cmd_ne_mps: np.ndarray, horizon_s: float,
                           model: ResponseModel) -> np.ndarray:
    """How far vehicles move in `horizon_s` (m, NE; arrays (..., 2)): at their velocity for the
    model's dead time, then converging on the command they have been sent with its time
    constant (the acceleration limits left out: a look-ahead, not a simulation)."""
    v, c = np.asarray(vel_ne_mps, dtype=float), np.asarray(cmd_ne_mps, dtype=float)
    dead, tau = model.dead_s, model.tau_s
    rest = max(horizon_s - dead, 0.0)
    return v * min(dead, horizon_s) + c * rest + (v - c) * tau * (1.0 - np.exp(-rest / tau))

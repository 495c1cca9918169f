"""Multirotor translational dynamics for the mock autopilot: a delayed, jerk-limited first-order
velocity response, calibrated per autopilot against its SITL."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ResponseModel:
    """How the horizontal velocity follows its setpoint: after `dead_s`, dv/dt = (v_cmd - v) /
    tau_s, at most `max_accel_mps2`, the acceleration changing at most `max_jerk_mps3`."""

    tau_s: float = 0.3
    max_accel_mps2: float = 4.0
    max_jerk_mps3: float | None = None
    dead_s: float = 0.0


# Fitted to each SITL's response through the bridge (command logged -> GLOBAL_POSITION_INT
# velocity back, least squares over three vector-sum flights; bench/mock_vs_sitl.py re-measures):
# ArduCopter 4.7: 2.5 m/s^2 and 5 m/s^3 are its WPNAV_ACCEL / PSC_JERK_XY defaults
# (residual 0.13 m/s rms). PX4 SIH: slow first order, no limit binding (residual 0.2 m/s rms).
ARDUCOPTER_SITL = ResponseModel(tau_s=0.5, max_accel_mps2=2.5, max_jerk_mps3=5.0, dead_s=0.1)
PX4_SIH = ResponseModel(tau_s=1.4, max_accel_mps2=3.0, max_jerk_mps3=None, dead_s=0.05)
IDEAL = ResponseModel()  # the mock before calibration: quick, no dead time
RESPONSES = {"ardupilot": ARDUCOPTER_SITL, "px4": PX4_SIH, "ideal": IDEAL}


class MultirotorDynamics:
    """The horizontal velocity follows a ResponseModel; climb and descent a first order with the
    acceleration limit. Speed and climb/descent limits apply to the setpoint.

    State in the vehicle's own local NED frame (metres, m/s). The ground is at down = 0: on it
    the vehicle cannot move horizontally and only a climb command lifts it off.
    """

    def __init__(self, tau_s: float = 0.3, max_accel_mps2: float = 4.0, max_speed_h_mps: float = 6.0,
                 max_climb_mps: float = 2.5, max_descent_mps: float = 1.5, max_jerk_mps3: float | None = None,
                 dead_s: float = 0.0) -> None:
        self.tau_s = tau_s
        self.max_accel_mps2 = max_accel_mps2
        self.max_jerk_mps3 = max_jerk_mps3
        self.dead_s = dead_s
        self.max_speed_h_mps = max_speed_h_mps
        self.max_climb_mps = max_climb_mps
        self.max_descent_mps = max_descent_mps
        self.pos_ned_m = np.zeros(3)
        self.vel_ned_mps = np.zeros(3)
        self._accel_h = np.zeros(2)
        self._queue: deque = deque()  # (time it takes effect, command) during the dead time
        self._current = np.zeros(2)  # the horizontal command in effect
        self._t = 0.0

    @classmethod
    def responding_like(cls, model: ResponseModel, **kw) -> "MultirotorDynamics":
        return cls(tau_s=model.tau_s, max_accel_mps2=model.max_accel_mps2, max_jerk_mps3=model.max_jerk_mps3,
                   dead_s=model.dead_s, **kw)

    @property
    def on_ground(self) -> bool:
        return self.pos_ned_m[2] >= -1e-3

    def _delayed(self, cmd: np.ndarray, dt_s: float) -> np.ndarray:
        """The horizontal command as it was dead_s ago."""
        self._t += dt_s
        if self.dead_s <= 0:
            return cmd
        self._queue.append((self._t + self.dead_s, cmd))
        while self._queue and self._queue[0][0] <= self._t + 1e-9:
            self._current = self._queue.popleft()[1]
        return self._current

    def step(self, vel_cmd_ned_mps: np.ndarray, dt_s: float) -> None:
        cmd = np.asarray(vel_cmd_ned_mps, dtype=float).copy()
        if self.on_ground and cmd[2] >= 0.0:  # resting on the ground: only a climb lifts off
            self.vel_ned_mps = np.zeros(3)
            self._accel_h = np.zeros(2)
            self._queue.clear()
            self._current = np.zeros(2)
            self._t += dt_s
            return
        speed_h = np.hypot(cmd[0], cmd[1])
        if speed_h > self.max_speed_h_mps:
            cmd[:2] *= self.max_speed_h_mps / speed_h
        cmd[2] = np.clip(cmd[2], -self.max_climb_mps, self.max_descent_mps)
        cmd[:2] = self._delayed(cmd[:2].copy(), dt_s)
        tau = max(self.tau_s, dt_s)
        accel_h = (cmd[:2] - self.vel_ned_mps[:2]) / tau
        a_h = np.hypot(accel_h[0], accel_h[1])
        if a_h > self.max_accel_mps2:
            accel_h *= self.max_accel_mps2 / a_h
        if self.max_jerk_mps3 is not None:
            change = accel_h - self._accel_h
            n = np.hypot(change[0], change[1])
            if n > self.max_jerk_mps3 * dt_s:
                accel_h = self._accel_h + change * (self.max_jerk_mps3 * dt_s / n)
        self._accel_h = accel_h
        accel_d = np.clip((cmd[2] - self.vel_ned_mps[2]) / max(0.3, dt_s), -self.max_accel_mps2, self.max_accel_mps2)
        self.vel_ned_mps = self.vel_ned_mps + np.array([accel_h[0], accel_h[1], accel_d]) * dt_s
        self.pos_ned_m = self.pos_ned_m + self.vel_ned_mps * dt_s
        if self.pos_ned_m[2] >= 0.0:  # touched down: no sinking, no sliding
            self.pos_ned_m[2] = 0.0
            self.vel_ned_mps = np.zeros(3)
            self._accel_h = np.zeros(2)

"""Multirotor translational dynamics for the mock autopilot: a first-order velocity response."""

from __future__ import annotations

import numpy as np


class MultirotorDynamics:
    """dv/dt = (v_cmd - v) / tau, with acceleration, horizontal speed and climb/descent limits.

    State in the vehicle's own local NED frame (metres, m/s). The ground is at down = 0: on it
    the vehicle cannot move horizontally and only a climb command lifts it off.
    """

    def __init__(self, tau_s: float = 0.3, max_accel_mps2: float = 4.0, max_speed_h_mps: float = 6.0,
                 max_climb_mps: float = 2.5, max_descent_mps: float = 1.5) -> None:
        self.tau_s = tau_s
        self.max_accel_mps2 = max_accel_mps2
        self.max_speed_h_mps = max_speed_h_mps
        self.max_climb_mps = max_climb_mps
        self.max_descent_mps = max_descent_mps
        self.pos_ned_m = np.zeros(3)
        self.vel_ned_mps = np.zeros(3)

    @property
    def on_ground(self) -> bool:
        return self.pos_ned_m[2] >= -1e-3

    def step(self, vel_cmd_ned_mps: np.ndarray, dt_s: float) -> None:
        cmd = np.asarray(vel_cmd_ned_mps, dtype=float).copy()
        if self.on_ground and cmd[2] >= 0.0:  # resting on the ground: only a climb lifts off
            self.vel_ned_mps = np.zeros(3)
            return
        speed_h = np.hypot(cmd[0], cmd[1])
        if speed_h > self.max_speed_h_mps:
            cmd[:2] *= self.max_speed_h_mps / speed_h
        cmd[2] = np.clip(cmd[2], -self.max_climb_mps, self.max_descent_mps)
        accel = (cmd - self.vel_ned_mps) / max(self.tau_s, dt_s)
        a_h = np.hypot(accel[0], accel[1])
        if a_h > self.max_accel_mps2:
            accel[:2] *= self.max_accel_mps2 / a_h
        accel[2] = np.clip(accel[2], -self.max_accel_mps2, self.max_accel_mps2)
        self.vel_ned_mps = self.vel_ned_mps + accel * dt_s
        self.pos_ned_m = self.pos_ned_m + self.vel_ned_mps * dt_s
        if self.pos_ned_m[2] >= 0.0:  # touched down: no sinking, no sliding
            self.pos_ned_m[2] = 0.0
            self.vel_ned_mps = np.zeros(3)

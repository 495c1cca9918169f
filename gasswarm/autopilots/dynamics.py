"""Multirotor translational dynamics for the mock autopilot: the horizontal velocity follows the
one response model (core/response.py, fitted per autopilot against its SITL); climb and descent a
first order."""

from __future__ import annotations

import numpy as np

from gasswarm.core.response import ResponseModel, VelocityResponse


class MultirotorDynamics:
    """The horizontal velocity follows a ResponseModel; climb and descent a first order with the
    acceleration limit. Speed and climb/descent limits apply to the setpoint.

    State in the vehicle's own local NED frame (metres, m/s). The ground is at down = 0: on it
    the vehicle cannot move horizontally and only a climb command lifts it off.
    """

    def __init__(self, model: ResponseModel = ResponseModel(), max_speed_h_mps: float = 6.0,
                 max_climb_mps: float = 2.5, max_descent_mps: float = 1.5) -> None:
        self.model = model
        self.max_speed_h_mps = max_speed_h_mps
        self.max_climb_mps = max_climb_mps
        self.max_descent_mps = max_descent_mps
        self.pos_ned_m = np.zeros(3)
        self.vel_ned_mps = np.zeros(3)
        self._horizontal = VelocityResponse(model)

    @classmethod
    def responding_like(cls, model: ResponseModel, **kw) -> "MultirotorDynamics":
        return cls(model, **kw)

    @property
    def on_ground(self) -> bool:
        return self.pos_ned_m[2] >= -1e-3

    def step(self, vel_cmd_ned_mps: np.ndarray, dt_s: float) -> None:
        cmd = np.asarray(vel_cmd_ned_mps, dtype=float).copy()
        h = self._horizontal
        if self.on_ground and cmd[2] >= 0.0:  # resting on the ground: only a climb lifts it off
            self.vel_ned_mps = np.zeros(3)
            h.idle(dt_s)
            return
        speed_h = np.hypot(cmd[0], cmd[1])
        if speed_h > self.max_speed_h_mps:
            cmd[:2] *= self.max_speed_h_mps / speed_h
        cmd[2] = np.clip(cmd[2], -self.max_climb_mps, self.max_descent_mps)
        h.vel = self.vel_ned_mps[:2].copy()
        vel_h = h.step(cmd[:2], dt_s)
        accel_d = np.clip((cmd[2] - self.vel_ned_mps[2]) / max(0.3, dt_s), -self.model.max_accel_mps2,
                          self.model.max_accel_mps2)
        self.vel_ned_mps = np.array([vel_h[0], vel_h[1], self.vel_ned_mps[2] + accel_d * dt_s])
        self.pos_ned_m = self.pos_ned_m + self.vel_ned_mps * dt_s
        if self.pos_ned_m[2] >= 0.0:  # touched down: no sinking, no sliding
            self.pos_ned_m[2] = 0.0
            self.vel_ned_mps = np.zeros(3)
            h.hold()

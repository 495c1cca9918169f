"""Multirotor translational dynamics for the mock autopilot: the horizontal velocity follows the
one response model (core/response.py, fitted per autopilot against its SITL); climb and descent a
first order.

FleetDynamics steps every vehicle of a mock at once (arrays (N, 3)): at 250 vehicles one numpy
step for all costs what one vehicle's step did. MultirotorDynamics is one vehicle: a row of a
fleet (its own fleet of one when it flies alone, as in the vehicle's tests).
"""

from __future__ import annotations

import numpy as np

from gasswarm.core.response import ResponseModel, VelocityResponse

ON_GROUND_M = 1e-3  # down within this of the ground: resting on it


class FleetDynamics:
    """N vehicles: the horizontal velocity follows a ResponseModel; climb and descent a first
    order with the acceleration limit. Speed and climb/descent limits apply to the setpoint.

    State in each vehicle's own local NED frame (metres, m/s), rows of `pos_ned_m` and
    `vel_ned_mps` (N, 3), updated in place (a vehicle's row is a view that stays valid). The
    ground is at down = 0: on it a vehicle cannot move horizontally and only a climb command
    lifts it off.
    """

    def __init__(self, model: ResponseModel = ResponseModel(), n: int = 1, max_speed_h_mps: float = 6.0,
                 max_climb_mps: float = 2.5, max_descent_mps: float = 1.5) -> None:
        self.model, self.n = model, n
        self.max_speed_h_mps = max_speed_h_mps
        self.max_climb_mps = max_climb_mps
        self.max_descent_mps = max_descent_mps
        self.pos_ned_m = np.zeros((n, 3))
        self.vel_ned_mps = np.zeros((n, 3))
        self._horizontal = VelocityResponse(model, (n,))

    def on_ground(self) -> np.ndarray:
        """(N,) bool."""
        return self.pos_ned_m[:, 2] >= -ON_GROUND_M

    def step(self, vel_cmd_ned_mps: np.ndarray, dt_s: float) -> None:
        """Every vehicle dt_s on towards its command (N, 3)."""
        cmd = np.array(vel_cmd_ned_mps, dtype=float).reshape(self.n, 3)
        pos, vel, h = self.pos_ned_m, self.vel_ned_mps, self._horizontal
        resting = self.on_ground() & (cmd[:, 2] >= 0.0)  # on the ground: only a climb lifts it off
        speed_h = np.hypot(cmd[:, 0], cmd[:, 1])
        cmd[:, :2] *= (self.max_speed_h_mps / np.maximum(speed_h, self.max_speed_h_mps))[:, None]
        np.clip(cmd[:, 2], -self.max_climb_mps, self.max_descent_mps, out=cmd[:, 2])
        h.vel = vel[:, :2].copy()
        vel_h = h.step(cmd[:, :2], dt_s)
        accel_d = np.clip((cmd[:, 2] - vel[:, 2]) / max(0.3, dt_s), -self.model.max_accel_mps2,
                          self.model.max_accel_mps2)
        new_vel = np.column_stack([vel_h, vel[:, 2] + accel_d * dt_s])
        new_pos = pos + new_vel * dt_s
        down = new_pos[:, 2] >= 0.0  # touched down: no sinking, no sliding
        new_pos[down, 2] = 0.0
        new_pos[resting] = pos[resting]
        stopped = down | resting
        new_vel[stopped] = 0.0
        if stopped.any():
            h.hold(stopped)
        pos[...] = new_pos
        vel[...] = new_vel


class MultirotorDynamics:
    """One vehicle: row `index` of `fleet`, or a fleet of its own (model and limits as
    FleetDynamics). `pos_ned_m` and `vel_ned_mps` are views of its row: written in place or
    assigned, they change the fleet's."""

    def __init__(self, model: ResponseModel = ResponseModel(), max_speed_h_mps: float = 6.0,
                 max_climb_mps: float = 2.5, max_descent_mps: float = 1.5,
                 fleet: FleetDynamics | None = None, index: int = 0) -> None:
        self.fleet = fleet or FleetDynamics(model, 1, max_speed_h_mps, max_climb_mps, max_descent_mps)
        self.index = index
        self.model = self.fleet.model

    @classmethod
    def responding_like(cls, model: ResponseModel, **kw) -> "MultirotorDynamics":
        return cls(model, **kw)

    @property
    def pos_ned_m(self) -> np.ndarray:
        return self.fleet.pos_ned_m[self.index]

    @pos_ned_m.setter
    def pos_ned_m(self, value) -> None:
        self.fleet.pos_ned_m[self.index] = value

    @property
    def vel_ned_mps(self) -> np.ndarray:
        return self.fleet.vel_ned_mps[self.index]

    @vel_ned_mps.setter
    def vel_ned_mps(self, value) -> None:
        self.fleet.vel_ned_mps[self.index] = value

    @property
    def on_ground(self) -> bool:
        return bool(self.fleet.pos_ned_m[self.index, 2] >= -ON_GROUND_M)

    def step(self, vel_cmd_ned_mps: np.ndarray, dt_s: float) -> None:
        """This vehicle alone (a fleet of one); a fleet's members are stepped by the fleet."""
        if self.fleet.n != 1:
            raise RuntimeError("a member of a fleet moves with FleetDynamics.step, all at once")
        self.fleet.step(np.asarray(vel_cmd_ned_mps, dtype=float)[None], dt_s)

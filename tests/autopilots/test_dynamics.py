import numpy as np
import pytest

from gasswarm.autopilots.dynamics import MultirotorDynamics
from gasswarm.core.response import ResponseModel


def airborne(max_speed_h_mps: float = 6.0, **model) -> MultirotorDynamics:
    d = MultirotorDynamics(ResponseModel(**model), max_speed_h_mps=max_speed_h_mps)
    d.pos_ned_m = np.array([0.0, 0.0, -10.0])
    return d


def test_first_order_step_response():
    d = airborne(tau_s=0.5, max_accel_mps2=100.0)
    dt = 0.001
    for _ in range(500):  # one time constant
        d.step(np.array([2.0, 0.0, 0.0]), dt)
    assert d.vel_ned_mps[0] == pytest.approx(2.0 * (1 - np.exp(-1.0)), rel=0.01)


def test_acceleration_and_speed_limits():
    d = airborne(tau_s=0.01, max_accel_mps2=2.0, max_speed_h_mps=3.0)
    d.step(np.array([10.0, 0.0, 0.0]), 0.1)
    assert d.vel_ned_mps[0] == pytest.approx(0.2)  # 2 m/s^2 for 0.1 s
    for _ in range(100):
        d.step(np.array([10.0, 0.0, 0.0]), 0.1)
    assert d.vel_ned_mps[0] == pytest.approx(3.0)


def test_ground_stops_sinking_and_sliding():
    d = MultirotorDynamics()
    for _ in range(50):
        d.step(np.array([2.0, 0.0, 1.0]), 0.02)
    assert d.on_ground and np.allclose(d.vel_ned_mps, 0) and np.allclose(d.pos_ned_m, 0)
    for _ in range(50):
        d.step(np.array([0.0, 0.0, -1.0]), 0.02)
    assert not d.on_ground


class _OneVehicle:
    """MultirotorDynamics as it was before the fleet (6853401), one vehicle of numpy 3-vectors:
    the reference the fleet's arithmetic must reproduce."""

    def __init__(self, model, max_speed_h_mps=6.0, max_climb_mps=2.5, max_descent_mps=1.5):
        from gasswarm.core.response import VelocityResponse

        self.model, self.max_speed_h_mps = model, max_speed_h_mps
        self.max_climb_mps, self.max_descent_mps = max_climb_mps, max_descent_mps
        self.pos_ned_m, self.vel_ned_mps = np.zeros(3), np.zeros(3)
        self._horizontal = VelocityResponse(model)

    def step(self, vel_cmd_ned_mps, dt_s):
        cmd = np.asarray(vel_cmd_ned_mps, dtype=float).copy()
        h = self._horizontal
        if self.pos_ned_m[2] >= -1e-3 and cmd[2] >= 0.0:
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
        if self.pos_ned_m[2] >= 0.0:
            self.pos_ned_m[2] = 0.0
            self.vel_ned_mps = np.zeros(3)
            h.hold()


def test_fleet_moves_each_vehicle_as_it_moved_alone_before():
    """One FleetDynamics step for all is each vehicle's step as the per-vehicle dynamics took
    it before the fleet (ground, limits, dead time and jerk, touch-down), to 1e-9."""
    from gasswarm.autopilots.dynamics import FleetDynamics
    from gasswarm.core.response import ARDUCOPTER_SITL

    rng = np.random.default_rng(3)
    n = 7
    fleet = FleetDynamics(ARDUCOPTER_SITL, n)
    alone = [_OneVehicle(ARDUCOPTER_SITL) for _ in range(n)]
    start = np.column_stack([rng.uniform(-5, 5, (n, 2)), -rng.uniform(0, 3, n)])
    start[0, 2] = 0.0  # one on the ground
    fleet.pos_ned_m[...] = start
    for d, p in zip(alone, start):
        d.pos_ned_m = p.copy()
    grounded = 0
    for _ in range(300):
        cmd = rng.uniform([-8, -8, -2], [8, 8, 2], (n, 3))
        fleet.step(cmd, 0.02)
        for d, c in zip(alone, cmd):
            d.step(c, 0.02)
        grounded += int(fleet.on_ground().sum())
        np.testing.assert_allclose(fleet.pos_ned_m, [d.pos_ned_m for d in alone], atol=1e-9)
        np.testing.assert_allclose(fleet.vel_ned_mps, [d.vel_ned_mps for d in alone], atol=1e-9)
    assert 0 < grounded < 300 * n  # on the ground and in the air, both flown
    member = MultirotorDynamics(fleet=fleet, index=2)
    member.pos_ned_m[2] = -4.0  # a view: written in place, the fleet's row changes
    assert fleet.pos_ned_m[2, 2] == -4.0

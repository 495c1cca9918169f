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


def test_fleet_moves_each_vehicle_as_it_moves_alone():
    """One FleetDynamics step for all is each vehicle's own step (ground, limits, touch-down)."""
    from gasswarm.autopilots.dynamics import FleetDynamics
    from gasswarm.core.response import ARDUCOPTER_SITL

    rng = np.random.default_rng(3)
    n = 7
    fleet = FleetDynamics(ARDUCOPTER_SITL, n)
    alone = [MultirotorDynamics(ARDUCOPTER_SITL) for _ in range(n)]
    start = np.column_stack([rng.uniform(-5, 5, (n, 2)), -rng.uniform(0, 3, n)])
    start[0, 2] = 0.0  # one on the ground
    fleet.pos_ned_m[...] = start
    for d, p in zip(alone, start):
        d.pos_ned_m = p
    for _ in range(300):
        cmd = rng.uniform([-8, -8, -2], [8, 8, 2], (n, 3))
        fleet.step(cmd, 0.02)
        for d, c in zip(alone, cmd):
            d.step(c, 0.02)
    np.testing.assert_allclose(fleet.pos_ned_m, [d.pos_ned_m for d in alone], atol=1e-9)
    np.testing.assert_allclose(fleet.vel_ned_mps, [d.vel_ned_mps for d in alone], atol=1e-9)
    member = MultirotorDynamics(fleet=fleet, index=2)
    member.pos_ned_m[2] = -4.0  # a view: written in place, the fleet's row changes
    assert fleet.pos_ned_m[2, 2] == -4.0

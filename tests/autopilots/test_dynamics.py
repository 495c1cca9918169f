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

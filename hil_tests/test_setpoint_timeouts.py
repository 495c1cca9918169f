"""What each autopilot does when the bridge dies mid-flight (its setpoint stream stops).

ArduPilot (GUIDED): keeps the last velocity for GUID_TIMEOUT = 3 s, then stops and holds, still
in GUIDED. PX4 (OFFBOARD): after COM_OF_LOSS_T = 1 s without setpoints, fails safe to HOLD.
Flown over real sockets with the bridge's own link, which is then closed as if it crashed.
"""

import numpy as np
import pytest

from gasswarm.autopilots.mock.types import MockVehicleParams
from hil_tests.helpers import link_to


def fly_then_kill_the_bridge(mock, vel=(2.0, 0.0, 0.0)):
    link = link_to(mock)
    link.prepare_flight(5.0)
    end = link.clock.now() + 3.0
    while link.clock.now() < end:
        link.command_velocity(np.array(vel))
        link.clock.sleep(0.1)
    link.close()  # the bridge is gone: no more setpoints, no more heartbeats
    return mock.vehicles[0].last_setpoint_s  # what the autopilot's timeout counts from (not close's end)


def wait_until(mock, t_s):
    mock.clock.sleep(t_s - mock.clock.now())


def test_ardupilot_keeps_going_until_guid_timeout_then_stops(mock_factory):
    mock = mock_factory("ardupilot")
    vehicle = mock.vehicles[0]
    t_dead = fly_then_kill_the_bridge(mock)
    wait_until(mock, t_dead + 2.0)
    assert vehicle.dynamics.vel_ned_mps[0] == pytest.approx(2.0, abs=0.1)  # within GUID_TIMEOUT
    wait_until(mock, t_dead + 5.0)
    assert np.linalg.norm(vehicle.dynamics.vel_ned_mps) < 0.05
    assert vehicle.stats.setpoint_timeouts == 1 and vehicle.mode == "GUIDED" and vehicle.armed


def test_px4_fails_safe_to_hold_after_offboard_loss(mock_factory):
    mock = mock_factory("px4", speedup=2.0)  # 0.4 s to spare before COM_OF_LOSS_T: 200 ms of wall time, not 40
    vehicle = mock.vehicles[0]
    t_dead = fly_then_kill_the_bridge(mock)
    wait_until(mock, t_dead + 0.6)
    assert vehicle.mode == "OFFBOARD"
    wait_until(mock, t_dead + 2.5)
    assert vehicle.mode == "HOLD" and vehicle.stats.setpoint_timeouts == 1
    wait_until(mock, t_dead + 4.0)
    assert np.linalg.norm(vehicle.dynamics.vel_ned_mps) < 0.05 and vehicle.armed


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_with_the_gcs_failsafe_on_a_dead_bridge_sends_the_vehicle_home(mock_factory, flavour):
    """FS_GCS_ENABLE / NAV_DLL_ACT set to RTL (off as shipped): the bridge's 1 Hz heartbeat is
    what the autopilot watches; 5 s after it stops the vehicle returns to launch and lands."""
    mock = mock_factory(flavour, params=MockVehicleParams(ekf_ready_s=1.0, gcs_failsafe="rtl", gcs_timeout_s=5.0))
    vehicle = mock.vehicles[0]
    t_dead = fly_then_kill_the_bridge(mock)
    assert not vehicle.stats.failsafes  # 3 s of flight with the bridge alive: no failsafe
    wait_until(mock, t_dead + 3.5)
    assert vehicle.mode != "RTL"
    wait_until(mock, t_dead + 7.0)
    assert vehicle.mode in ("RTL", "LAND") and vehicle.stats.failsafes[0].startswith("GCS failsafe (RTL)")
    wait_until(mock, t_dead + 25.0)
    assert not vehicle.armed and np.linalg.norm(vehicle.dynamics.pos_ned_m[:2]) < 1.0  # home, landed

"""The adapter against a faulty mock link: latency is measured, refusals are retried, a TCP
autopilot that closes its socket is reconnected."""

import time

import numpy as np
import pytest

from gasswarm.bridge.mavlink_dialect import mavlink
from gasswarm.bridge.mavlink_vehicle import LinkSettings
from gasswarm.bridge.vehicle_state import VehicleState
from gasswarm.sim.link_faults import LinkFaults
from hil_tests.test_link_against_mock import link_to

M = mavlink


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_timesync_measures_the_link_latency(mock_factory, flavour):
    mock = mock_factory(flavour, faults=LinkFaults(latency_ms=200.0))
    link = link_to(mock)
    try:
        link.clock.sleep(5.0)
        assert link.latency_s == pytest.approx(0.2, abs=0.03)
    finally:
        link.close()


def test_temporarily_rejected_commands_are_sent_again(mock_factory):
    mock = mock_factory("px4", faults=LinkFaults(refuse_pct=50.0, seed=3))
    link = link_to(mock, LinkSettings(ack_attempts=12))
    try:
        link.request_streams()  # five commands, each refused half the time
        assert link.counters.command_retries > 0
        assert mock.vehicles[0].intervals_s[M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == pytest.approx(0.1)
    finally:
        link.close()


def test_a_denied_command_is_not_retried(mock_factory):
    from gasswarm.bridge.vehicle_link import CommandRefused

    mock = mock_factory("ardupilot", faults=LinkFaults(deny_commands=["NAV_TAKEOFF"]))
    link = link_to(mock)
    try:
        with pytest.raises(CommandRefused, match="MAV_CMD_NAV_TAKEOFF refused with MAV_RESULT_DENIED"):
            link.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)
        assert mock.vehicles[0].stats.commands[M.MAV_CMD_NAV_TAKEOFF] == 1
    finally:
        link.close()


def test_tcp_link_reconnects_when_the_autopilot_closes_it(mock_factory):
    mock = mock_factory("ardupilot")
    link = link_to(mock)
    try:
        link.request_streams()
        link.wait_position()
        mock.endpoints[0].drop_clients()  # as SITL does when it restarts
        time.sleep(0.5)
        before = link.counters.messages
        deadline = time.monotonic() + 10
        while link.counters.messages == before and time.monotonic() < deadline:
            time.sleep(0.05)
        assert link.counters.messages > before  # connected again: heartbeats flow
        assert link.seconds_since_heartbeat < 2.0
    finally:
        link.close()


def test_extrapolated_state_dead_reckons_by_age_and_latency():
    s = VehicleState(10.0, np.array([1.0, 2.0, -5.0]), np.array([2.0, 0.0, -1.0]), 5.0, 0.0, True, "GUIDED")
    now = s.extrapolated(10.1, latency_s=0.2)
    np.testing.assert_allclose(now.pos_ned_m, [1.6, 2.0, -5.3])
    assert now.alt_rel_m == pytest.approx(5.3) and now.time_s == 10.0
    np.testing.assert_allclose(s.extrapolated(20.0).pos_ned_m, [3.0, 2.0, -6.0])  # capped at 1 s

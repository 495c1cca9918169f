"""The adapter against a faulty mock link: latency is measured, refusals are retried, a TCP
autopilot that closes its socket is reconnected."""

import socket
import threading
import time

import numpy as np
import pytest

from gasswarm.mavlink.dialect import mavlink
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.settings import LinkSettings
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.core.clock import ScaledClock
from gasswarm.autopilots.link_faults import LinkFaults
from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN
from hil_tests.helpers import link_to

M = mavlink


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_timesync_measures_the_link_latency(mock_factory, flavour):
    # at speed-up 1: at the fixture's 10 every millisecond of wall time the two processes take to
    # answer counts ten times (0.23-0.25 s measured in one CI run, against the 0.2 injected)
    mock = mock_factory(flavour, speedup=1.0, faults=LinkFaults(latency_ms=200.0))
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
    from gasswarm.bridge.link.vehicle_link import CommandRefused

    mock = mock_factory("ardupilot", faults=LinkFaults(deny_commands=["NAV_TAKEOFF"]))
    link = link_to(mock)
    try:
        with pytest.raises(CommandRefused, match="MAV_CMD_NAV_TAKEOFF refused with MAV_RESULT_DENIED"):
            link.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)
        assert mock.vehicles[0].stats.commands[M.MAV_CMD_NAV_TAKEOFF] == 1
    finally:
        link.close()


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_a_vehicle_whose_every_ack_is_lost_still_flies_by_what_it_is_seen_doing(mock_factory, flavour):
    """Streams, mode, arming, take-off and landing, each confirmed by the vehicle's messages
    (the stream's rate, the HEARTBEAT's mode and arming, the altitude) when no ACK comes back."""
    from gasswarm.bridge.link.vehicle_link import LinkTimeout

    mock = mock_factory(flavour, faults=LinkFaults(ack_loss_pct=100.0))
    said: list[str] = []
    link = link_to(mock, LinkSettings(ack_attempts=4), log=said.append)
    try:
        link.prepare_flight(3.0)
        assert link.state().alt_rel_m > 1.5 and link.mode == mock.vehicles[0].flavour.velocity_mode
        link.land()
        assert mock.vehicles[0].mode == "LAND" and not link.armed
        done = [m for m in said if "but the vehicle shows it done" in m]
        assert any("SET_MESSAGE_INTERVAL" in m for m in done) and any("NAV_TAKEOFF" in m for m in done)
        assert any("COMPONENT_ARM_DISARM" in m for m in done)
        # a command whose effect the bridge cannot see still needs its ACK
        with pytest.raises(LinkTimeout, match="no COMMAND_ACK for MAV_CMD_REQUEST_MESSAGE after 4 attempts"):
            link.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert mock.vehicles[0].stats.commands[M.MAV_CMD_REQUEST_MESSAGE] == 4
    finally:
        link.close()


def test_a_refusal_of_a_command_sent_again_after_its_lost_ack_is_not_the_last_word(mock_factory):
    """ArduCopter refuses a second take-off once in the air (MAV_RESULT_FAILED; the mock's
    ArduPilot does too): when the first one's ACK was lost, that refusal is not a failure if the
    vehicle is then seen doing it. Here "seen doing it" is the second take-off having reached the
    mock, so that the first timeout cannot already see it done."""
    from gasswarm.bridge.link.vehicle_link import CommandRefused

    mock = mock_factory("ardupilot")
    vehicle = mock.vehicles[0]
    sent = lambda: vehicle.stats.commands.get(M.MAV_CMD_NAV_TAKEOFF, 0)  # noqa: E731
    vehicle.ack_lost = lambda: sent() in (1, 3)  # the first ACK of each of the two commands below
    vehicle.forced_result = lambda cmd: M.MAV_RESULT_FAILED if cmd == M.MAV_CMD_NAV_TAKEOFF and sent() > 1 else None
    link = link_to(mock)
    try:
        link.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0, done=lambda: sent() > 1)
        assert sent() == 2 and link.counters.acks_inferred == 1
        with pytest.raises(CommandRefused, match="MAV_RESULT_FAILED"):  # not seen done: refused it stays
            link.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0, done=lambda: False)
        assert sent() == 4 and link.counters.acks_inferred == 1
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


def test_tcp_link_keeps_reconnecting_while_the_autopilot_is_down():
    """SITL restarting takes seconds: longer than one round of connection attempts. The link
    goes on trying (RECONNECT_PAUSE_S between rounds) and the other links are never blocked."""
    ap = M.MAVLink(None, srcSystem=1, srcComponent=1)
    heartbeat = ap.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4, 3).pack(ap)

    def serve(listener, stop):
        conn, _ = listener.accept()
        with conn:
            while not stop.is_set():
                try:
                    conn.sendall(heartbeat)
                except OSError:
                    return
                time.sleep(0.1)

    def listen(port=0):
        s = socket.socket()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen(1)
        return s

    listener = listen()
    port = listener.getsockname()[1]
    stop = threading.Event()
    server = threading.Thread(target=serve, args=(listener, stop), daemon=True)
    server.start()
    messages = []
    # one round of tries takes 0.3 s here: the autopilot stays down for 2 s, several rounds
    link = MavlinkVehicle("v", f"tcp:127.0.0.1:{port}", 1, DEFAULT_ORIGIN, ScaledClock(1.0),
                          LinkSettings(connect_tries=3, connect_retry_wall_s=0.1), log=messages.append)
    try:
        link.connect()
        stop.set()  # the autopilot goes down: connection and listener closed
        server.join(2)
        listener.close()
        time.sleep(2.0)
        assert any("reconnect failed" in m for m in messages), messages
        assert link.seconds_since_heartbeat > 1.5
        listener, stop = listen(port), threading.Event()  # and comes back on its port
        server = threading.Thread(target=serve, args=(listener, stop), daemon=True)
        server.start()
        deadline = time.monotonic() + 5
        while link.seconds_since_heartbeat > 0.5 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert link.seconds_since_heartbeat <= 0.5, messages
        assert any(m.startswith("v: reconnected to") for m in messages)
    finally:
        link.close()
        stop.set()
        listener.close()

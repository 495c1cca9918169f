"""MAVLink 2 signing between the adapter and the mock autopilot, over real loopback sockets."""

import pytest

from gasswarm.mavlink.dialect import mavlink, signing_key
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.settings import LinkSettings
from gasswarm.bridge.link.vehicle_link import LinkTimeout
from gasswarm.core.clock import ScaledClock
from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN
from hil_tests.helpers import link_to

M = mavlink
KEY = signing_key(passphrase="correct horse battery staple")
OTHER = signing_key(passphrase="a different secret")
QUICK = dict(ack_timeout_s=0.5, ack_attempts=2, heartbeat_timeout_s=3.0)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_signed_link_commands_the_vehicle(mock_factory, flavour):
    mock = mock_factory(flavour, signing_keys={1: KEY})
    link = link_to(mock, LinkSettings(signing_key=KEY))
    try:
        link.request_streams()
        link.wait_position()
        assert link.counters.unsigned_rejected == 0 and link.counters.messages > 0
        guard = mock.endpoints[0].guard
        assert guard.unsigned_rejected == 0 and guard.bad_signature == 0
    finally:
        link.close()


def test_mock_rejects_unsigned_commands(mock_factory):
    mock = mock_factory("ardupilot", signing_keys={1: KEY})
    # the adapter accepts the signed telemetry only if it holds the key; without one it takes
    # all (nothing to check with), so it hears the vehicle but cannot command it
    link = link_to(mock, LinkSettings(**QUICK))
    try:
        with pytest.raises(LinkTimeout, match="no COMMAND_ACK for MAV_CMD_SET_MESSAGE_INTERVAL"):
            link.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1e5)
        assert mock.endpoints[0].guard.unsigned_rejected >= 2
        assert sum(mock.vehicles[0].stats.commands.values()) == 0
    finally:
        link.close()


def unconnected(mock, settings, sysid=None, log=None) -> MavlinkVehicle:
    port = mock.ports[0]
    return MavlinkVehicle("v0", port.connection, sysid or port.sysid, DEFAULT_ORIGIN,
                          ScaledClock(mock.clock.speedup), settings, log=log or (lambda m: None))


def test_mock_rejects_commands_signed_with_another_key(mock_factory):
    mock = mock_factory("ardupilot", signing_keys={1: KEY})
    link = unconnected(mock, LinkSettings(signing_key=OTHER, **QUICK))
    try:
        with pytest.raises(LinkTimeout, match="no HEARTBEAT"):
            link.connect()  # our check fails on its heartbeats too
        assert link.counters.messages == 0
        assert mock.endpoints[0].guard.bad_signature >= 1  # and it rejected our signed heartbeats
    finally:
        link.close()


def test_adapter_rejects_unsigned_telemetry(mock_factory):
    mock = mock_factory("px4")  # not signing
    link = unconnected(mock, LinkSettings(signing_key=KEY, **QUICK))
    try:
        with pytest.raises(LinkTimeout, match="no HEARTBEAT"):
            link.connect()
        assert link.counters.unsigned_rejected > 0 and link.counters.messages == 0
    finally:
        link.close()


def test_messages_from_other_systems_are_counted_and_named_once(mock_factory):
    mock = mock_factory("ardupilot", vehicles=1, sysids=[7])
    said = []
    link = unconnected(mock, LinkSettings(heartbeat_timeout_s=2.0), sysid=1, log=said.append)
    try:
        with pytest.raises(LinkTimeout, match="no HEARTBEAT from sysid 1"):
            link.connect()
        assert link.counters.foreign >= 1 and link.counters.messages == 0
        named = [m for m in said if "from sysid 7 compid 1" in m]
        assert len(named) == 1
    finally:
        link.close()

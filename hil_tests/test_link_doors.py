"""A vehicle's UDP link is a door too: once its autopilot is heard, the link hears only that
address and sends only there (pymavlink's udpin sent to every address that ever wrote to it,
and read from any). Over real loopback sockets, against the mock's PX4 (UDP)."""

import socket
import time

import numpy as np

from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.transport import REPIN_AFTER_S
from gasswarm.core.clock import ScaledClock
from gasswarm.mavlink.dialect import mavlink
from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN

M = mavlink


def stranger() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.7", 0))
    s.settimeout(0.5)
    return s


def spoofs(sysid: int) -> list[bytes]:
    """The vehicle's own sysid: a HEARTBEAT and a position 15 m off."""
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    lat, lon, alt = DEFAULT_ORIGIN.to_geodetic(15.0, 0.0, -5.0)
    return [mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 4).pack(mav),
            mav.global_position_int_encode(10_000, int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 5000, 0, 0, 0, 0).pack(mav)]


def test_a_stranger_on_a_udp_link_is_neither_heard_nor_sent_to(mock_factory):
    mock = mock_factory("px4", speedup=1.0)
    port = mock.ports[0]
    link = MavlinkVehicle("v0", port.connection, port.sysid, DEFAULT_ORIGIN, ScaledClock(1.0), log=lambda m: None)
    s = stranger()
    try:
        link.connect()
        assert link.clock.wait(link._position_seen, 10.0)
        link.start_setpoints()
        here = link.state().pos_ne_m.copy()
        addr = ("127.0.0.1", int(port.connection.rsplit(":", 1)[1]))
        for _ in range(50):
            for frame in spoofs(port.sysid):
                s.sendto(frame, addr)
        time.sleep(0.5)
        assert link.counters.foreign_address == 100
        np.testing.assert_allclose(link.state().pos_ne_m, here, atol=0.5)  # not 15 m off
        try:  # the bridge's heartbeats and setpoints go to the vehicle, not to whoever wrote
            data = s.recv(4096)
        except socket.timeout:
            data = b""
        assert data == b""
    finally:
        link.close()
        s.close()


def test_a_silent_vehicle_may_be_heard_again_from_a_new_address(mock_factory):
    """An autopilot restarted on another port (or a router restarted): after REPIN_AFTER_S of
    silence the link takes the address a new HEARTBEAT of its vehicle comes from, and says so."""
    mock = mock_factory("px4", speedup=1.0)
    port = mock.ports[0]
    logs = []
    link = MavlinkVehicle("v0", port.connection, port.sysid, DEFAULT_ORIGIN, ScaledClock(1.0), log=logs.append)
    s = stranger()
    try:
        link.connect()
        addr = ("127.0.0.1", int(port.connection.rsplit(":", 1)[1]))
        mock.stop()  # the vehicle goes silent
        time.sleep(1.0)
        s.sendto(spoofs(port.sysid)[0], addr)  # too soon: still the old address's link
        time.sleep(0.3)
        assert link.counters.foreign_address == 1
        time.sleep(REPIN_AFTER_S)
        s.sendto(spoofs(port.sysid)[0], addr)
        deadline = time.monotonic() + 5.0
        while not any("now heard from 127.0.0.7" in m for m in logs):
            assert time.monotonic() < deadline, logs[-5:]
            time.sleep(0.05)
    finally:
        link.close()
        s.close()

"""A vehicle's gas reading shared with the others: one NAMED_VALUE_FLOAT "GAS" from its
companion computer, sent over the link (a real UDP socket) and heard by the others' links."""

import socket

import pytest

from gasswarm.mavlink.dialect import mavlink
from gasswarm.mavlink.shared_reading import COMPANION_COMPID, decode, encode_gas_reading, is_gas_reading
from tests.bridge.link.helpers import feed, link_hearing


def test_a_gas_reading_is_a_float32_named_value_from_the_vehicles_companion():
    msg = decode(encode_gas_reading(3, 123.456789, 5000))
    assert msg.get_type() == "NAMED_VALUE_FLOAT" and is_gas_reading(msg)
    assert (msg.get_srcSystem(), msg.get_srcComponent()) == (3, COMPANION_COMPID)
    assert msg.value == pytest.approx(123.456789, rel=1e-6) and msg.value != 123.456789  # float32 on the wire
    assert msg.time_boot_ms == 5000


def test_a_peers_gas_reading_is_kept_and_other_named_values_are_not():
    link, clock = link_hearing()
    feed(link, 2, lambda tx: tx.named_value_float_encode(1, b"GAS", 42.0))
    feed(link, 2, lambda tx: tx.named_value_float_encode(1, b"BATT", 7.0))
    assert link.peer_readings() == {2: (42.0, clock.t)}
    link.hear_shared(encode_gas_reading(1, 99.0, 0))  # its own vehicle's: not a peer's
    link.hear_shared(encode_gas_reading(3, 5.0, 0))
    assert set(link.peer_readings()) == {2, 3}


def test_share_reading_sends_the_frame_on_the_link():
    from pymavlink import mavutil

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5.0)
    link, _ = link_hearing()
    # the link's socket alone (connect() would wait for an autopilot's HEARTBEAT)
    link._conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{rx.getsockname()[1]}")
    try:
        buf = link.share_reading(17.5)
        data, _ = rx.recvfrom(1024)
        assert data == buf
        (msg,) = mavlink.MAVLink(None).parse_buffer(data)
        assert is_gas_reading(msg) and msg.value == pytest.approx(17.5) and msg.get_srcSystem() == 1
    finally:
        link._conn.close()
        rx.close()


def test_shared_readings_are_finite_from_known_peers_not_a_flood_and_aged():
    """Finding 8: readings were unauthenticated, NaN and inf were taken, nothing aged out."""
    from gasswarm.bridge.link.peers import READING_MAX_AGE_S, READING_MIN_INTERVAL_S

    link, clock = link_hearing(peers=(2, 3))
    for value in (float("nan"), float("inf"), -1.0):
        feed(link, 2, lambda tx, v=value: tx.named_value_float_encode(1, b"GAS", v))
    for sysid in range(100, 120):  # spoofed sysids: no such peer
        feed(link, sysid, lambda tx: tx.named_value_float_encode(1, b"GAS", 99.0))
    assert link.peer_readings() == {}
    assert link.counters.readings_refused == 3
    for _ in range(10):  # a flood from one peer: one in each READING_MIN_INTERVAL_S
        feed(link, 2, lambda tx: tx.named_value_float_encode(1, b"GAS", 42.0))
    assert link.peer_readings() == {2: (42.0, clock.t)} and link.counters.readings_refused == 12
    clock.t += READING_MIN_INTERVAL_S
    feed(link, 2, lambda tx: tx.named_value_float_encode(1, b"GAS", 43.0))
    assert link.peer_readings() == {2: (43.0, clock.t)}
    clock.t += READING_MAX_AGE_S + 0.1  # no news: aged out
    assert link.peer_readings() == {}

"""The fuzz campaign (hil_tests/faults/fuzz.py) at a small size: random and mutated MAVLink from an
unlisted address into every inbound socket while the swarm flies, and a flood. No frame of it
reaches a vehicle, the bridge raises nothing, and the setpoint stream never stalls."""

import pytest

from gasswarm.bridge.mission import AT_SOURCE
from hil_tests.faults.fuzz import ROUTER, per_drone_flight, relay_flight

SPEEDUP = 5.0
FUZZ = {"rate_hz": 500.0, "seconds": 6.0, "seed": 7}


def check(row: dict) -> None:
    assert row["frames_tried"] > 1000, row
    assert row["reached_a_vehicle"] == 0, row
    assert row["bridge_exceptions"] == 0, row
    assert row["stream_gaps"] == 0, row  # no silence anywhere near the autopilot's setpoint timeout
    # the first there finds it, the others stop at its stand-off (or, one bridge per drone, behind one still flown)
    assert all(o in AT_SOURCE or o == "no_progress" for o in row["outcomes"]), row


@pytest.mark.parametrize("signed", [False, True])
def test_fuzz_into_both_gcs_outputs_reaches_no_vehicle(tmp_path, signed):
    row = relay_flight(tmp_path, FUZZ, speedup=SPEEDUP, signed=signed)
    check(row)
    assert row["gcs_forwarded"] == 0  # the campaign's own GCS sends nothing to forward
    refused = row["gcs_refused"]
    if signed:  # read (within the strangers' budget) and refused by their signatures
        assert refused.get("unsigned", 0) + refused.get("bad_signature", 0) > 0 and refused.get("rate", 0) > 0, refused
    else:  # refused by address, unread
        assert refused.get("not_allowed", 0) > 0, refused


@pytest.mark.skipif(not ROUTER.exists(), reason=f"mavlink-router is not at {ROUTER}")
def test_fuzz_into_a_mavlink_router_network_of_signed_bridges_reaches_no_vehicle(tmp_path):
    row = per_drone_flight(tmp_path, dict(FUZZ, after_s=20.0), speedup=SPEEDUP)
    check(row)
    assert len(row["outcomes"]) == 3 and row["link_refused"]["foreign_address"] > 0
    assert row["vehicle_rejected"]["unsigned_rejected"] > 0  # the router passed it on; the vehicles refused it


def test_a_flood_into_the_gcs_port_and_the_links_stalls_nothing(tmp_path):
    """At 2x, not 5x: a stream gap counts from half PX4's 1 s setpoint timeout, 100 ms of wall
    time at 5x, which a loaded machine's scheduling alone took (1 and 3 gaps in two loaded runs); at 2x it is
    250 ms. The demo's own cruise speed keeps the flight as short."""
    row = relay_flight(tmp_path, None, flavour="px4", speedup=2.0, cruise_mps=2.0,
                       flood={"rate_hz": 3000.0, "seconds": 6.0, "ports": 300})
    check(row)
    assert row["link_foreign_address"] > 1000  # the links' own ports were flooded, and dropped it unread


def test_the_measure_sees_a_frame_the_relay_let_through(tmp_path):
    """What the relay forwards for a GCS is in the link's .tlog too, under the GCS's ids: it must
    count as reached, not as the bridge's own (before, a forwarded force-disarm counted as sent)."""
    from gasswarm.mavlink.dialect import mavlink
    from gasswarm.mavlink.tlog import TlogWriter
    from hil_tests.faults.fuzz import reached

    w = TlogWriter(tmp_path / "alpha.tlog")
    bridge, gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190), mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
    w.write(bridge.heartbeat_encode(6, 8, 0, 0, 4).pack(bridge))
    w.write(gcs.command_long_encode(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0).pack(gcs))  # relayed
    w.close()
    vehicle = {"sysid": 1, "input": {"accepted": {"HEARTBEAT": 1, "COMMAND_LONG": 1}}}
    assert reached([vehicle], {1: tmp_path / "alpha.tlog"}) == 1

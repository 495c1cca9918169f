"""Fuzzing (hypothesis) of every input a stranger or a typo controls: the config loader, the
MAVLink input path on both sides (random bytes, mutated frames, well-formed messages with any
field values), and the CAN decoder. No crash, no hang (pytest-timeout), a clear error."""

import math

import can
import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gasswarm.can.protocol import GasArrayProtocol
from gasswarm.can.validation import SensorValidator
from gasswarm.mavlink.flavours import ARDUPILOT, PX4
from gasswarm.mavlink.dialect import mavlink
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.peers import PLAUSIBLE_SPEED_MPS
from gasswarm.core.clock import ScaledClock
from gasswarm.config import ConfigError, load_scenario
from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN
from gasswarm.autopilots.mock.transport import InputGuard
from gasswarm.autopilots.mock.vehicle import MockVehicle
from hil_tests.helpers import ROOT

M = mavlink
FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
DEMO = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                    st.text(max_size=12))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=10), inner, max_size=4)),
                      max_leaves=12)


def _set_path(data, path, value):
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


def _paths(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


DEMO_PATHS = list(_paths(DEMO))


def _load(tmp_path, text: str):
    path = tmp_path / "fuzz.yaml"
    path.write_text(text)
    try:
        load_scenario(path)
    except ConfigError as e:
        assert str(e).startswith(str(path)), e  # it names the file
        # The error quotes the value it got, so the word alone may be the user's own.
        assert "Traceback (most recent call last)" not in str(e)


@FUZZ
@given(st.text(max_size=300))
def test_config_loader_takes_any_text(tmp_path_factory, text):
    _load(tmp_path_factory.mktemp("c"), text)


@FUZZ
@given(st.sampled_from(DEMO_PATHS), values)
def test_config_loader_takes_any_value_in_any_field(tmp_path_factory, path, value):
    import copy

    data = copy.deepcopy(DEMO)
    _set_path(data, path, value)
    try:
        text = yaml.safe_dump(data)
    except yaml.representer.RepresenterError:
        return
    _load(tmp_path_factory.mktemp("c"), text)


# ---------------------------------------------------------------- MAVLink, mock side
def _mock(flavour=ARDUPILOT) -> tuple[MockVehicle, InputGuard, list]:
    sent = []
    v = MockVehicle(1, flavour, DEFAULT_ORIGIN, sent.append)
    return v, InputGuard(), sent


def _valid_frames() -> list[bytes]:
    gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)
    msgs = [gcs.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0),
            gcs.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
            gcs.command_long_encode(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 33, 1e5, 0, 0, 0, 0, 0),
            gcs.set_position_target_local_ned_encode(0, 1, 1, 1, 0x0DC7, 0, 0, 0, 1, 2, 0, 0, 0, 0, 0, 0),
            gcs.timesync_encode(0, 12345)]
    return [bytes(m.pack(gcs)) for m in msgs]


VALID = _valid_frames()


@FUZZ
@given(st.binary(max_size=600))
def test_mock_input_path_takes_random_bytes(data):
    v, guard, _ = _mock()
    guard.dispatch(guard.parser(), data, lambda m: v.handle(m, 10.0))
    v.step(10.5)
    assert v.stats.errors == 0


@FUZZ
@given(st.lists(st.tuples(st.integers(0, len(VALID) - 1), st.integers(0, 400), st.integers(0, 255)), max_size=8))
def test_mock_input_path_takes_mutated_frames(mutations):
    v, guard, _ = _mock(PX4)
    stream = bytearray(b"".join(VALID * 3))
    for _, pos, byte in mutations:
        stream[pos % len(stream)] = byte
    parser = guard.parser()
    guard.dispatch(parser, bytes(stream), lambda m: v.handle(m, 10.0))
    v.step(11.0)
    assert v.stats.errors == 0


floats = st.floats(allow_nan=True, allow_infinity=True, width=32)


@FUZZ
@given(st.integers(0, 65535), st.lists(floats, min_size=7, max_size=7), st.integers(0, 255), st.integers(0, 255))
def test_mock_answers_any_command_long_with_an_ack(command, params, target, component):
    v, guard, sent = _mock()
    gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)
    frame = gcs.command_long_encode(target, component, command, 0, *params).pack(gcs)
    guard.dispatch(guard.parser(), frame, lambda m: v.handle(m, 10.0))
    v.step(10.1)
    assert v.stats.errors == 0
    acks = [m for m in M.MAVLink(None).parse_buffer(b"".join(sent)) or [] if m.get_type() == "COMMAND_ACK"]
    if target in (0, 1) and component in (0, 1):
        assert len(acks) == 1 and acks[0].command == command


@FUZZ
@given(st.integers(0, 0xFFFF), floats, floats, floats, floats, floats, floats, floats, floats, floats,
       st.integers(0, 255))
def test_mock_takes_any_setpoint(mask, x, y, z, vx, vy, vz, afx, afy, yaw, frame):
    v, guard, _ = _mock(PX4)
    gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)
    msg = gcs.set_position_target_local_ned_encode(0, 1, 1, frame, mask, x, y, z, vx, vy, vz, afx, afy, 0, yaw, 0)
    guard.dispatch(guard.parser(), msg.pack(gcs), lambda m: v.handle(m, 10.0))
    v.step(12.0)
    assert v.stats.errors == 0
    assert np.all(np.isfinite(v.dynamics.pos_ned_m)) or frame not in (1, 8)


# ---------------------------------------------------------------- MAVLink, bridge side
def _link() -> MavlinkVehicle:
    link = MavlinkVehicle("fuzz", "udpin:127.0.0.1:0", 1, DEFAULT_ORIGIN, ScaledClock(1.0), log=lambda m: None)
    link._conn = type("C", (), {"mav": M.MAVLink(None)})()
    return link


ints32 = st.integers(-2**31, 2**31 - 1)


@FUZZ
@given(st.binary(max_size=600))
def test_adapter_input_path_takes_random_bytes(data):
    link, parser = _link(), M.MAVLink(None)
    parser.robust_parsing = True
    for msg in parser.parse_buffer(data) or ():
        link._on_message(msg)


@FUZZ
@given(ints32, ints32, ints32, ints32, st.integers(-32768, 32767), st.integers(-32768, 32767),
       st.integers(-32768, 32767), st.integers(0, 2**32 - 1))
def test_adapter_keeps_a_sane_state_whatever_position_arrives(lat, lon, alt, rel, vx, vy, vz, boot_ms):
    link = _link()
    ap = M.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = M.MAVLink(None)
    for msg in (ap.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4, 3),
                ap.global_position_int_encode(boot_ms, lat, lon, alt, rel, vx, vy, vz, 0)):
        for m in parser.parse_buffer(msg.pack(ap)) or ():
            link._on_message(m)
    s = link.state()
    impossible = (lat == 0 and lon == 0) or abs(lat) > 900_000_000 or abs(lon) > 1_800_000_000
    too_fast = not impossible and math.hypot(vx, vy) / 100.0 > PLAUSIBLE_SPEED_MPS
    assert (s is None) == (impossible or too_fast)  # no fix, not on Earth, faster than it flies: dropped
    assert link.counters.bad_position == int(impossible)
    assert link.counters.implausible_position == int(too_fast)
    if s is not None:
        assert np.all(np.isfinite(s.pos_ned_m)) and math.isfinite(s.alt_rel_m)


# ---------------------------------------------------------------- CAN
PROTOCOL = GasArrayProtocol(node_id=1)


@FUZZ
@given(st.integers(0, 0x1FFFFFFF), st.binary(max_size=8), st.booleans(), st.booleans(), st.booleans())
def test_can_decoder_and_validator_take_any_frame(arb_id, data, extended, remote, error):
    if not extended:
        arb_id &= 0x7FF
    msg = can.Message(arbitration_id=arb_id, data=data, is_extended_id=extended, is_remote_frame=remote and not error,
                      is_error_frame=error, dlc=len(data))
    validator = SensorValidator(list(range(6)), [0] * 6, [4095] * 6, stale_s=0.2)
    decoded = PROTOCOL.decode(msg)
    validator.on_decoded(1.0, decoded)
    snap = validator.snapshot(1.05)
    assert len(snap.valid) == 6


@FUZZ
@given(st.lists(st.binary(min_size=6, max_size=6), max_size=20))
def test_can_measurement_frames_with_any_payload(payloads):
    validator = SensorValidator(list(range(6)), [0] * 6, [4095] * 6, stale_s=0.2)
    for k, data in enumerate(payloads):
        msg = can.Message(arbitration_id=PROTOCOL.measurement_id, data=data, is_extended_id=False)
        validator.on_decoded(1.0 + k * 0.01, PROTOCOL.decode(msg))
    snap = validator.snapshot(1.0 + len(payloads) * 0.01)
    assert all(np.isfinite(v) or not ok for v, ok in zip(snap.raw, snap.valid))

import can
import pytest

from gasswarm.can.protocol import BoardStatus, GasArrayProtocol, Measurement, Rejected


@pytest.fixture
def proto():
    return GasArrayProtocol(node_id=3)


def test_measurement_round_trip_and_layout(proto):
    m = Measurement(sensor_index=2, raw=0x1234, sequence=7, fault=False, saturated=True, warmup=False, heater_off=True)
    msg = proto.encode_measurement(m)
    assert msg.arbitration_id == 0x303 and not msg.is_extended_id and msg.dlc == 6
    # byte 0 index, bytes 1-2 raw little-endian, byte 3 sequence, byte 4 flags (bit 1 saturated, bit 3 heater off)
    assert bytes(msg.data) == bytes([0x02, 0x34, 0x12, 0x07, 0b1010, 0x00])
    assert proto.decode(msg) == m


def test_status_round_trip(proto):
    s = BoardStatus(node_id=3, state="RUN", sensor_count=6, uptime_s=100, supply_v=5.0, sequence=9)
    msg = proto.encode_status(s)
    assert msg.arbitration_id == 0x703 and msg.dlc == 8
    assert proto.decode(msg) == s


def test_ids_follow_node_and_base():
    p = GasArrayProtocol(node_id=5, measurement_base_id=0x180, status_base_id=0x600)
    assert (p.measurement_id, p.status_id) == (0x185, 0x605)
    with pytest.raises(ValueError, match="node_id"):
        GasArrayProtocol(node_id=200)
    with pytest.raises(ValueError, match="11 bits"):
        GasArrayProtocol(node_id=1, measurement_base_id=0x7FF)


def test_frames_that_are_not_ours_or_not_usable(proto):
    assert proto.decode(can.Message(arbitration_id=0x304, data=bytes(6), is_extended_id=False)) is None  # other node
    assert proto.decode(can.Message(arbitration_id=0x303, data=bytes(6), is_extended_id=True)) is None
    short = proto.decode(can.Message(arbitration_id=0x303, data=bytes(4), is_extended_id=False))
    assert isinstance(short, Rejected) and short.reason == "bad_dlc" and "4 bytes, expected 6" in short.detail
    assert proto.decode(can.Message(arbitration_id=0x303, is_remote_frame=True, dlc=6, is_extended_id=False)).reason \
        == "remote_frame"
    assert proto.decode(can.Message(is_error_frame=True)).reason == "error_frame"

"""Every validation rule, with crafted decoded frames and explicit times."""

import pytest

from gasswarm.can.protocol import BoardStatus, Measurement, Rejected
from gasswarm.can.validation import SensorValidator


def meas(index, raw, seq, **flags):
    base = dict(fault=False, saturated=False, warmup=False, heater_off=False)
    base.update(flags)
    return Measurement(index, raw, seq, **base)


def validator(**kw):
    kw.setdefault("stale_s", 0.5)
    return SensorValidator([0, 1, 2], [10, 10, 10], [60000, 60000, 60000], **kw)


def feed_all(v, t, raws=(100, 200, 300), seq=1):
    for i, raw in enumerate(raws):
        v.on_decoded(t, meas(i, raw, seq))


def test_valid_readings_and_ages():
    v = validator()
    feed_all(v, 1.0)
    snap = v.snapshot(1.1)
    assert snap.valid.tolist() == [True, True, True] and snap.raw.tolist() == [100, 200, 300]
    assert snap.age_s.tolist() == pytest.approx([0.1, 0.1, 0.1])


def test_no_data_yet_is_invalid():
    snap = validator().snapshot(0.0)
    assert not snap.valid.any() and snap.reasons == ("no data",) * 3


def test_unknown_ids_bad_dlc_and_undecodable_are_counted():
    v = validator()
    v.on_decoded(0.0, None)
    v.on_decoded(0.0, Rejected("bad_dlc"))
    v.on_decoded(0.0, Rejected("undecodable"))
    v.on_decoded(0.0, Rejected("error_frame"))
    v.on_decoded(0.0, meas(9, 100, 1))  # a sensor index that is not configured
    c = v.counters
    assert (c["unknown_id"], c["bad_dlc"], c["undecodable"], c["error_frame"], c["unknown_sensor"]) == (1, 1, 1, 1, 1)
    assert c["frames"] == 5


def test_out_of_range_and_saturated_are_invalid_until_a_good_reading():
    v = validator()
    feed_all(v, 0.0)
    v.on_decoded(0.1, meas(0, 65000, 2))
    v.on_decoded(0.1, meas(1, 500, 2, saturated=True))
    snap = v.snapshot(0.15)
    assert snap.valid.tolist() == [False, False, True]
    assert snap.reasons[0] == "out of range (raw 65000)" and v.counters["out_of_range"] == 2
    v.on_decoded(0.2, meas(0, 400, 3))
    assert v.snapshot(0.25).valid[0]


def test_fault_and_warmup_flags():
    v = validator()
    v.on_decoded(0.0, meas(0, 100, 1, fault=True))
    v.on_decoded(0.0, meas(1, 100, 1, warmup=True))
    v.on_decoded(0.0, meas(2, 100, 1, heater_off=True))
    snap = v.snapshot(0.1)
    assert snap.reasons == ("fault flag", "warming up", "heater off")
    assert v.counters["fault"] == 1 and v.counters["warmup"] == 2


def test_stale_sensor_is_left_out_and_counted_once():
    v = validator(stale_s=0.5)
    feed_all(v, 0.0)
    v.on_decoded(0.6, meas(0, 101, 2))
    v.on_decoded(0.6, meas(1, 201, 2))
    snap = v.snapshot(0.7)  # sensor 2 last seen at 0.0
    assert snap.valid.tolist() == [True, True, False] and snap.reasons[2].startswith("stale")
    v.snapshot(0.8)
    assert v.counters["stale"] == 1
    v.on_decoded(0.9, meas(2, 301, 2))
    assert v.snapshot(0.95).valid.all()


def test_stuck_sensor():
    v = validator(stuck_s=2.0, stale_s=1.0)
    for k in range(30):
        t = 0.1 * k
        v.on_decoded(t, meas(0, 100, k + 1))  # never changes
        v.on_decoded(t, meas(1, 100 + k, k + 1))
        v.on_decoded(t, meas(2, 300 + k, k + 1))
    snap = v.snapshot(2.95)
    assert snap.valid.tolist() == [False, True, True] and snap.reasons[0].startswith("stuck")
    assert v.counters["stuck"] == 1
    v.on_decoded(3.0, meas(0, 150, 31))
    assert v.snapshot(3.05).valid[0]


def test_sequence_gaps_and_duplicates():
    v = validator()
    v.on_decoded(0.0, meas(0, 100, 250))
    v.on_decoded(0.1, meas(0, 101, 253))  # 251 and 252 lost
    v.on_decoded(0.2, meas(0, 102, 253))  # duplicate: ignored
    v.on_decoded(0.3, meas(0, 103, 1))  # wraps: 254, 255, 0 lost
    assert v.counters["sequence_gap"] == 5 and v.counters["duplicate"] == 1
    assert v.snapshot(0.3).raw[0] == 103


def test_board_heartbeat_and_fault():
    v = validator(board_timeout_s=1.0, stale_s=5.0)
    v.on_decoded(0.0, BoardStatus(1, "RUN", 3, 0, 5.0, 1))
    feed_all(v, 0.5)
    assert v.snapshot(0.9).valid.all()
    snap = v.snapshot(1.2)  # no heartbeat since 0.0
    assert not snap.valid.any() and snap.reasons[0] == "board heartbeat lost" and v.counters["board_lost"] == 1
    v.on_decoded(1.3, BoardStatus(1, "FAULT", 3, 1, 5.0, 2))
    assert v.snapshot(1.4).reasons == ("board fault",) * 3
    v.on_decoded(1.5, BoardStatus(1, "RUN", 3, 1, 5.0, 3))
    assert v.snapshot(1.6).valid.all()


def test_bus_errors_are_counted():
    v = validator()
    v.on_bus_error()
    assert v.counters["bus_error"] == 1

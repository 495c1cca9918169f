import json

import pytest

from gasswarm.bridge.outputs.flight_log import FlightLog, read_log

RECORD = {"t_s": 1.5, "vehicle": "a", "boot_s": 3.0, "pos_n_m": 1.0, "pos_e_m": 2.0, "pos_d_m": -5.0,
          "alt_rel_m": 5.0, "vel_n_mps": 0.1, "vel_e_mps": 0.2, "vel_d_mps": 0.0, "yaw_rad": 0.5, "mode": "GUIDED",
          "armed": True, "values": [1.5, 2.5, 3.5], "valid": [True, False, True], "cmd_vn_mps": 1.0,
          "cmd_ve_mps": 0.0, "cmd_vd_mps": 0.0, "hold": False, "reason": "following M",
          "nearest_m": 4.25}


@pytest.mark.parametrize("fmt", ["jsonl", "csv"])
def test_round_trip(tmp_path, fmt):
    log = FlightLog(tmp_path / f"log.{fmt}", fmt)
    log.write(RECORD)
    log.write({**RECORD, "t_s": 1.6, "nearest_m": None})  # flying alone
    log.close()
    rows = read_log(tmp_path / f"log.{fmt}")
    assert len(rows) == 2 and log.lines == 2
    assert rows[0]["values"] == [1.5, 2.5, 3.5] and rows[0]["valid"] == [True, False, True]
    assert rows[1]["t_s"] == 1.6 and rows[0]["armed"] is True and rows[0]["mode"] == "GUIDED"
    assert rows[0]["nearest_m"] == 4.25 and rows[1]["nearest_m"] is None


def test_each_line_is_on_disk_before_close(tmp_path):
    log = FlightLog(tmp_path / "log.jsonl")
    for i in range(5):
        log.write({**RECORD, "t_s": float(i)})
        lines = (tmp_path / "log.jsonl").read_text().splitlines()
        assert len(lines) == i + 1 and json.loads(lines[-1])["t_s"] == i
    log.close()
    log.write(RECORD)  # after close: ignored, not an exception

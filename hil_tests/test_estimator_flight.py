"""The source-estimating controller through the live bridge: mock autopilot, real sockets."""

from pathlib import Path

import yaml

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario
from hil_tests.conftest import free_base_port

ROOT = Path(__file__).resolve().parents[1]


def config(tmp_path, name: str, flavour: str) -> dict:
    data = yaml.safe_load((ROOT / "configs" / name).read_text())
    transport = "tcp" if flavour == "ardupilot" else "udp"
    data["autopilot"].update(flavour=flavour, base_port=free_base_port(len(data["vehicles"]), transport), speedup=5.0)
    data["output"]["dir"] = str(tmp_path)
    return data


def test_estimator_flies_three_noisy_sensor_vehicles_to_the_source(tmp_path):
    cfg = parse_scenario(config(tmp_path, "estimator_demo.yaml", "px4"))
    summary = SwarmRunner(cfg, live=False, log=lambda m: None).run()
    for v in summary["vehicles"]:
        assert v["error"] is None and v["outcome"] == "source_found", v
        assert v["final_distance_m"] < 0.5
        start = next(x for x in cfg.vehicles if x.name == v["vehicle"]).start_ne_m
        straight = (start[0] ** 2 + start[1] ** 2) ** 0.5
        assert straight / v["path_length_m"] > 0.8  # path efficiency


def test_puff_plume_with_mox_sensors_flies_and_logs(tmp_path):
    """Smoke: the time-varying plume and the sensor lag run through the live bridge."""
    data = config(tmp_path, "demo.yaml", "ardupilot")
    data["plume"] = {"kind": "puff", "wind_speed_mps": 1.5, "warm_up_s": 40.0, "seed": 2}
    data["sensors"]["dynamics"] = {"kind": "mox"}
    data["vehicles"] = data["vehicles"][:1]
    data["flight"]["max_flight_time_s"] = 8.0
    summary = SwarmRunner(parse_scenario(data), live=False, log=lambda m: None).run()
    (v,) = summary["vehicles"]
    assert v["error"] is None and v["landed"]
    assert summary["log_lines"] >= 60

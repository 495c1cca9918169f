"""The REINFORCE policy through the live bridge: numpy inference, mock autopilot, real sockets."""

from pathlib import Path

import yaml

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario
from hil_tests.conftest import free_base_port

ROOT = Path(__file__).resolve().parents[1]


def test_policy_flies_a_vehicle_to_the_source(tmp_path):
    data = yaml.safe_load((ROOT / "configs" / "policy_demo.yaml").read_text())
    data["autopilot"].update(base_port=free_base_port(1, "tcp"), speedup=5.0)
    data["vehicles"] = data["vehicles"][:1]
    data["output"] = {"dir": str(tmp_path)}
    summary = SwarmRunner(parse_scenario(data), live=False, log=lambda m: None).run()
    (v,) = summary["vehicles"]
    assert v["error"] is None and v["outcome"] == "source_found", v
    assert v["final_distance_m"] < 2.0
    assert 36.0 / v["path_length_m"] > 0.6  # 36 m straight line

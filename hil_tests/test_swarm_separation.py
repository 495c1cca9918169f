"""20 vehicles, each flying vector-sum (no collision avoidance of its own) at one source on the
mock autopilot: the safety envelope keeps every pair apart, by the mock's ground truth."""

from pathlib import Path

import pytest
import yaml

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario
from hil_tests.conftest import free_base_port
from tests.helpers import vector_sum_batches

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.timeout(300)
def test_twenty_vector_sum_vehicles_keep_their_separation(tmp_path, monkeypatch):
    batches = vector_sum_batches(monkeypatch)
    data = yaml.safe_load((ROOT / "configs" / "swarm20.yaml").read_text())
    data["autopilot"]["base_port"] = free_base_port(20, "tcp")
    data["output"]["dir"] = str(tmp_path)
    data["flight"]["max_flight_time_s"] = 60.0  # the crowd forms within a minute
    cfg = parse_scenario(data)
    summary = SwarmRunner(cfg, live=False, log=lambda m: None).run()
    assert all(v["error"] is None for v in summary["vehicles"])
    closest = summary["autopilot"]["min_separation"]["distance_m"]
    assert closest is not None and closest >= cfg.safety.min_separation_m, summary["autopilot"]["min_separation"]
    assert sum(sum(v["safety_violations"].values()) for v in summary["vehicles"]) == 0
    # the layer did act: vector-sum alone flies them into each other
    assert sum(v["safety_interventions"].get("separation", 0) for v in summary["vehicles"]) > 100
    assert all(v["landed"] for v in summary["vehicles"]), [v for v in summary["vehicles"] if not v["landed"]]
    # decided a group at a time (bridge/fleet_tick.py): most decisions in one batch with others of
    # their group of TICK_GROUP (two groups' ticks that came late, or a leg's first, in one turn: one batch)
    assert max(batches) >= 2, batches[:50]
    assert sum(b for b in batches if b > 1) > 0.5 * sum(batches), batches[:50]

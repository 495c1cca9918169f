"""The example plugin (examples/plugin_controller, installed by `make test`) on real
autopilots: the demo's three vehicles on ArduCopter SITL, flown by its entry-point kind."""

import pytest

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario
from hil_tests.sitl.conftest import sitl_config

pytestmark = pytest.mark.xdist_group("fixed_ports")  # SITL's fixed ports, as test_sitl_swarm.py


def test_the_example_plugin_finds_the_source_on_arducopter_sitl(tmp_path):
    data = sitl_config("ardupilot", tmp_path)
    data["controller"] = {"kind": "moth_cast", "threshold": 2.0, "stopping": data["controller"]["stopping"]}
    messages = []
    summary = SwarmRunner(parse_scenario(data), live=False, log=messages.append).run()
    found = [v for v in summary["vehicles"] if v["outcome"] == "source_found"]
    assert found and min(v["final_distance_m"] for v in found) < 2.0, (summary["vehicles"], messages[-20:])
    for v in summary["vehicles"]:
        assert v["error"] is None and not v["safety_violations"], v
        assert v["closest_approach_m"] >= 2.0, v

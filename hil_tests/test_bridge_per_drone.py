"""One bridge per drone: three `gasswarm fly --vehicle` processes, each with a link to its own
vehicle only, the links joined by MAVProxy as a router (every vehicle's telemetry to every
bridge, each bridge's commands to the vehicle they address). Each keeps clear of the others
from their GLOBAL_POSITION_INT heard on its link; the mock's ground truth judges separation."""


import pytest
import yaml

from gasswarm.config import parse_scenario
from hil_tests.helpers import MAVPROXY, ROOT, SPEEDUP, check_flown_apart, fly_per_drone


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (a dev dependency: pip install -e .[dev])")
def test_three_one_vehicle_bridges_through_a_router_keep_their_separation(mock_factory, tmp_path):
    data = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    cfg = parse_scenario(data)
    mock = mock_factory("ardupilot", vehicles=3, speedup=SPEEDUP, origin=cfg.origin.build(),
                        spawn_ne_m=[v.start_ne_m for v in cfg.vehicles], sysids=[v.sysid for v in cfg.vehicles])
    summaries = fly_per_drone(data, [p.connection for p in mock.ports], tmp_path, SPEEDUP)
    check_flown_apart(summaries, cfg, seek_state_heard=False)  # MAVProxy
    # no two came within min_separation_m: the mock's ground truth, every pair, ground included
    assert mock.stats()["min_separation"]["distance_m"] >= cfg.safety.min_separation_m


@pytest.mark.parametrize("signed", [True, False])
def test_a_bridge_that_hears_none_of_its_peers_refuses_to_take_off(mock_factory, tmp_path, signed):
    """Finding 4: signed, one bridge per drone, and the other drones' telemetry (each signed by
    its own key) was rejected without a word: the vehicle flew without separation. Here no
    router joins the links at all: the bridge says so while it waits, and does not arm."""
    data = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    if signed:
        for v in data["vehicles"]:
            v["signing"] = {"passphrase": f"the key of {v['name']}"}
    full = parse_scenario(data)
    keys = {v.sysid: v.signing.key() for v in full.vehicles} if signed else None
    mock = mock_factory("ardupilot", vehicles=1, speedup=SPEEDUP, origin=full.origin.build(),
                        spawn_ne_m=[full.vehicles[0].start_ne_m], sysids=[1], signing_keys=keys)
    data["autopilot"] = {"kind": "external", "speedup": SPEEDUP}
    for v in data["vehicles"]:  # the others' links go nowhere: no router joins them
        v["connection"] = mock.ports[0].connection if v["name"] == "alpha" else "udpin:127.0.0.1:9"
    data["flight"] = dict(data.get("flight", {}), peer_wait_s=4.0)
    data["output"]["dir"] = str(tmp_path)
    from gasswarm.bridge.runner import SwarmRunner
    from gasswarm.cli.fly import one_vehicle

    logs = []
    cfg = one_vehicle(parse_scenario(data), "alpha", tmp_path / "swarm.yaml")
    assert [p.name for p in cfg.peers] == ["bravo", "charlie"] and (cfg.peers[0].signing is not None) == signed
    summary = SwarmRunner(cfg, live=False, log=logs.append).run()
    v = summary["vehicles"][0]
    assert v["outcome"] == "error" and "refusing to take off without separation" in v["error"], v
    assert "bravo (sysid 2)" in v["error"] and "charlie (sysid 3)" in v["error"]
    assert any("NOT ARMING until every peer is heard" in m for m in logs)
    assert not mock.vehicles[0].armed and mock.vehicles[0].stats.setpoints == 0

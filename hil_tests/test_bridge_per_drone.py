"""One bridge per drone: three `gasswarm fly --vehicle` processes, each with a link to its own
vehicle only, the links joined by MAVProxy as a router (every vehicle's telemetry to every
bridge, each bridge's commands to the vehicle they address). Each keeps clear of the others
from their GLOBAL_POSITION_INT heard on its link; the mock's ground truth judges separation."""

import json
import subprocess
import sys

import pytest
import yaml

from gasswarm.bridge.vehicle_run import AT_SOURCE
from gasswarm.config import parse_scenario
from hil_tests.test_gcs_relay import MAVPROXY, free_udp_port
from hil_tests.test_swarm_e2e import ROOT

SPEEDUP = 5.0


def router(masters: list[str], outs: list[str], cwd) -> subprocess.Popen:
    """MAVProxy joining the vehicles' links; its own stream-rate requests off (--streamrate=-1),
    so the bridges' SET_MESSAGE_INTERVAL rates stand."""
    argv = [sys.executable, MAVPROXY, "--non-interactive", "--nowait", "--streamrate=-1", "--source-system=250",
            "--default-modules=link", "--state-basedir", str(cwd)]
    argv += [f"--master={m}" for m in masters] + [f"--out={o}" for o in outs]
    return subprocess.Popen(argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def fly_per_drone(data: dict, masters: list[str] | None, tmp_path, speedup: float,
                  ports: list[int] | None = None) -> list[dict]:
    """Each vehicle of `data` flown by its own `gasswarm fly --vehicle` process, its link the
    router's output for it; the router's masters are the vehicles' own links. The summaries.
    With masters None the caller runs the router, sending to the bridges on `ports`."""
    ports = ports or [free_udp_port() for _ in data["vehicles"]]
    data = dict(data, autopilot={"kind": "external", "speedup": speedup})
    data["vehicles"] = [dict(v, connection=f"udpin:127.0.0.1:{p}") for v, p in zip(data["vehicles"], ports)]
    data["output"] = dict(data["output"], dir=str(tmp_path))
    path = tmp_path / "swarm.yaml"
    path.write_text(yaml.safe_dump(data))
    proxy = router(masters, [f"udpout:127.0.0.1:{p}" for p in ports], tmp_path) if masters is not None else None
    bridges = [subprocess.Popen([sys.executable, "-m", "gasswarm", "fly", str(path), "--vehicle", v["name"], "--json",
                                 "--no-live"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for v in data["vehicles"]]
    try:
        results = [b.communicate(timeout=300) for b in bridges]
    finally:
        for b in bridges:
            if b.poll() is None:
                b.kill()
        if proxy is not None:
            proxy.terminate()
            proxy.wait(timeout=10)
    summaries = []
    for b, (out, err) in zip(bridges, results):
        assert b.returncode == 0, err[-2000:]
        summaries.append(json.loads(out))
    return summaries


def check_flown_apart(summaries: list[dict], cfg) -> list[dict]:
    vehicles = [s["vehicles"][0] for s in summaries]
    assert [v["vehicle"] for v in vehicles] == [v.name for v in cfg.vehicles]
    keep = cfg.safety.min_separation_m + cfg.safety.separation_buffer_m
    for v in vehicles:
        assert v["error"] is None, v
        assert v["landed"], v
        # the first there finds it; the others stop short of it, held off by the vehicle ahead
        # (a landed one, "sysid N") or waiting behind one still flown (no_progress)
        assert v["outcome"] in AT_SOURCE or v["outcome"] == "no_progress", v
        assert v["final_distance_m"] < 1.5 + 3 * keep, v
    assert sum(v["outcome"] == "source_found" for v in vehicles) >= 1
    # each bridge saw the others (their positions came through the router)
    assert all(v["closest_approach_m"] is not None and v["closest_approach_m"] < 15.0 for v in vehicles), vehicles
    return vehicles


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (a dev dependency: pip install -e .[dev])")
def test_three_one_vehicle_bridges_through_a_router_keep_their_separation(mock_factory, tmp_path):
    data = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    cfg = parse_scenario(data)
    mock = mock_factory("ardupilot", vehicles=3, speedup=SPEEDUP, origin=cfg.origin.build(),
                        spawn_ne_m=[v.start_ne_m for v in cfg.vehicles], sysids=[v.sysid for v in cfg.vehicles])
    summaries = fly_per_drone(data, [p.connection for p in mock.ports], tmp_path, SPEEDUP)
    check_flown_apart(summaries, cfg)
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

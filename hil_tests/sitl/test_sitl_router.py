"""One bridge per drone through mavlink-router, the router companion computers run (issue 26):
every drone's link and every bridge on one router network, as on a swarm's mesh radio
(docs/network.md draws it). Unlike MAVProxy, the router forwards between its own endpoints, so
each bridge hears the others' shared readings as well as every vehicle's position."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from gasswarm.config import parse_scenario
from gasswarm.experiments.run_report import pair_distances, tlog_tracks
from gasswarm.mavlink.tlog import read_tlog
from hil_tests.helpers import MAVLINK_ROUTERD, check_flown_apart, fly_per_drone, free_udp_port, mavlink_router
from hil_tests.sitl.conftest import ROOT, sitl_config

pytestmark = [pytest.mark.xdist_group("fixed_ports"),
              pytest.mark.skipif(not MAVLINK_ROUTERD.is_file(),
                                 reason=f"no mavlink-routerd at {MAVLINK_ROUTERD} (set MAVLINK_ROUTERD)")]


def fly_through_router(data: dict, flavour: str, sitl_factory, tmp_path: Path,
                       speedup: float | None = None) -> tuple[list[dict], object]:
    cfg = parse_scenario(data)
    swarm = sitl_factory(flavour, starts=[v.start_ne_m for v in cfg.vehicles], names=[v.name for v in cfg.vehicles],
                         origin=data["origin"], speedup=speedup)
    # the router's side of each drone's link: it connects to ArduCopter's TCP port, PX4 sends to it
    drones = [("tcp:" if flavour == "ardupilot" else "udp:") + i.connection.split(":", 1)[1] for i in swarm.instances]
    ports = [free_udp_port() for _ in cfg.vehicles]
    router = mavlink_router(drones, ports, tmp_path, [v.sysid for v in cfg.vehicles])
    try:
        summaries = fly_per_drone(data, None, tmp_path, swarm.speedup, ports)
    finally:
        router.terminate()
        router.wait(timeout=10)
    return summaries, cfg


def apart_by_every_bridge(summaries: list[dict], cfg, speedup: float) -> float:
    """The closest two vehicles came, by the positions each bridge heard (its .tlog holds every
    vehicle's, relayed by the router): every bridge must have heard every pair."""
    sysids = {v.name: v.sysid for v in cfg.vehicles}
    closest = np.inf
    for s in summaries:
        logged = list(read_tlog(Path(s["tlogs"][s["vehicles"][0]["vehicle"]])))
        pairs = pair_distances(tlog_tracks({n: logged for n in sysids}, sysids, cfg.origin.build(), speedup))
        assert len(pairs) == len(sysids) * (len(sysids) - 1) // 2, s["vehicles"][0]["vehicle"]
        closest = min(closest, min(float(d.min()) for _, d in pairs.values()))
    assert closest >= cfg.safety.min_separation_m, closest
    return closest


def test_the_swarm_method_per_drone_through_mavlink_router_on_ardupilot(sitl_factory, tmp_path):
    """configs/turbulent_demo.yaml (puff plume, the swarm method: readings shared as
    NAMED_VALUE_FLOAT), three `gasswarm fly --vehicle` processes on three ArduCopter SITL."""
    data = yaml.safe_load((ROOT / "configs" / "turbulent_demo.yaml").read_text())
    summaries, cfg = fly_through_router(data, "ardupilot", sitl_factory, tmp_path)
    vehicles = [s["vehicles"][0] for s in summaries]
    print({v["vehicle"]: (v["outcome"], v["closest_to_source_m"], v["readings_heard"]) for v in vehicles})
    for v in vehicles:
        assert v["error"] is None and v["landed"], v
        assert not v["safety_violations"], v
        # the others' readings came through the router, from both of them
        assert v["readings_shared"] >= 30 and len(v["readings_heard"]) == 2, v
        assert min(v["readings_heard"].values()) >= 10, v
    # one bridge per drone as in one process (three runs in one process: 0.15-0.50 m)
    assert min(v["closest_to_source_m"] for v in vehicles) < 1.5, vehicles
    print(f"closest pair {apart_by_every_bridge(summaries, cfg, 5.0):.2f} m")


def test_three_bridges_through_mavlink_router_on_px4(sitl_factory, tmp_path):
    data = sitl_config("px4", tmp_path)
    summaries, cfg = fly_through_router(data, "px4", sitl_factory, tmp_path)
    check_flown_apart(summaries, cfg)
    print(f"closest pair {apart_by_every_bridge(summaries, cfg, 1.0):.2f} m")


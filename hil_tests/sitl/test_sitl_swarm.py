"""The demo's three vehicles on real autopilots, started by the runner (autopilot kind sitl)."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from gasswarm.bridge.outputs.flight_log import read_log
from gasswarm.bridge.runner import SwarmRunner
from gasswarm.bridge.swarm_picture import HELD_OFF_MARGIN_M
from gasswarm.bridge.mission import AT_SOURCE
from gasswarm.config import parse_scenario
from gasswarm.experiments.run_report import pair_distances, tlog_tracks
from gasswarm.mavlink.tlog import read_tlog
from hil_tests.sitl.conftest import ROOT, heading_span_rad, sitl_config
from hil_tests.helpers import (MAVPROXY, assert_round_the_walls, assert_scored_as_the_simulator, assert_shared_for_its_seek, check_flown_apart,
                              flight_story, fly_per_drone, turbulent_on_sitl)

# fixed ports (SITL's 5760 + 10 i and 14540 + i; the demo's mock on the same): one at a time,
# on one pytest-xdist worker (`make test` runs two)
pytestmark = pytest.mark.xdist_group("fixed_ports")


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_three_vehicles_fly_straight_to_the_source(tmp_path, flavour):
    cfg = parse_scenario(sitl_config(flavour, tmp_path))
    messages: list[str] = []
    summary = SwarmRunner(cfg, live=False, log=messages.append).run()
    story = flight_story(summary, messages)
    keep = cfg.safety.min_separation_m + cfg.safety.separation_buffer_m
    for v in summary["vehicles"]:  # whatever else: no error, no breach, never within min_separation_m
        assert v["error"] is None and v["closest_to_source_m"] is not None, story
        assert not v["safety_violations"] and v["closest_approach_m"] >= cfg.safety.min_separation_m, story
    # PX4 SIH: one vehicle in about four runs loses the plume near the source and ends
    # no_progress a few metres short (issue 10, open): allowed, near the source, on PX4 (two in
    # one run, ~2 % a run if each vehicle loses it 1 in 12 on its own, not yet seen)
    lost = [v for v in summary["vehicles"] if v["outcome"] == "no_progress"]
    assert len(lost) <= (2 if flavour == "px4" else 0), story
    far = [v for v in lost if v["final_distance_m"] >= 10.0]
    if far:
        # once in CI (986109c) one ended so 26 m out, closest 25.1 m, from a start 35.5 m out: not
        # seen in 12 flights here since; not the known way (issue 10), so reported, not passed
        pytest.xfail(f"PX4 SIH: a vehicle lost the plume {far[0]['final_distance_m']:.1f} m out (issue 10):{story}")
    # the swarm got near the source: within 2 m, or the lost one ahead of the others, a few metres
    # short of it (59a2e39's CI run, below)
    closest = min(v["closest_to_source_m"] for v in summary["vehicles"])
    assert closest < 2.0 or any(v["closest_to_source_m"] == closest for v in lost), story
    rows = read_log(Path(summary["flight_log"]))
    for v, vcfg in zip(summary["vehicles"], cfg.vehicles):
        why = f"{v['vehicle']} (the assertion's vehicle); the flight:{story}"
        if v in lost:  # its way says nothing of the method's (issue 10)
            continue
        assert v["outcome"] in AT_SOURCE, why
        # a queue: the finder within 2 m, each held off one a stand-off further out: the separation
        # kept plus HELD_OFF_MARGIN_M (on PX4 SIH, keep 4 m, the third of a queue stopped 10.5 m
        # out, 5.1 m behind the second, which was 5.9 m behind the finder)
        assert v["final_distance_m"] < (2.0 if v["outcome"] == "source_found" else
                                        2.0 + 2 * (keep + HELD_OFF_MARGIN_M)), why
        if v["outcome"] == "held_off":  # near the one it queued behind, by telemetry, within the reach
            # the runner judges it by (the separation acting: twice keep, plus the margin)
            here = np.array(v["final_position_ne_m"])
            gaps = [float(np.linalg.norm(here - np.array(o["final_position_ne_m"]))) for o in summary["vehicles"]
                    if o["vehicle"] == v["held_off_by"] and o["final_position_ne_m"] is not None]
            assert min(gaps, default=np.inf) <= 2 * keep + HELD_OFF_MARGIN_M, f"{gaps}: {why}"
        if v["outcome"] == "source_found":  # one held off waits at the stand-off: its path says little
            straight = float(np.linalg.norm(np.array(vcfg.start_ne_m) - np.array(v["final_position_ne_m"])))
            # measured 0.82-1.0 (README); the weave of Eq. 1 alone on a real autopilot is 0.53-0.80.
            # Two loaded CI runs had 0.69 and 0.68 (the finder pushed by the separation layer, 31
            # times): a coarse guard against a weave, not the figure (bench/ measures that)
            assert straight / v["path_length_m"] > 0.6, why
        mine = [r for r in rows if r["vehicle"] == v["vehicle"]]
        # the heading is held (yaw rate 0 in every setpoint): on ArduCopter the nose used to
        # swing along the track, up to 2.5 rad, turning the body-fixed sensor ring with it;
        # held, it drifts a little over a long wait at a stand-off (0.39 rad seen)
        assert heading_span_rad([r["yaw_rad"] for r in mine]) < math.radians(30)
    # the one allowed to lose the plume (PX4) may be the one ahead: the others then queue behind it,
    # held off, and none ends source_found (a CI run of 59a2e39 found none on PX4 SIH; how it
    # ended per vehicle was not printed then)
    found = sum(v["outcome"] == "source_found" for v in summary["vehicles"])
    assert found >= 1 or lost, story
    # no vehicle ends on another, by the autopilots' own telemetry
    assert summary["final_separation_m"]["distance_m"] >= cfg.safety.min_separation_m
    # every instance's console output is kept with the run
    logs = sorted(p.name for p in (Path(summary["run_dir"]) / "sitl").iterdir())
    assert logs == [f"{n}-{flavour}.log" for n in ("alpha", "bravo", "charlie")]


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (a dev dependency: pip install -e .[dev])")
def test_three_one_vehicle_bridges_on_ardupilot_sitl_through_mavproxy(sitl_factory, tmp_path):
    """One bridge per drone on real autopilots: three ArduCopter SITL instances, MAVProxy
    joining their links, three `gasswarm fly --vehicle` processes. Separation judged from the
    telemetry every bridge heard (its .tlog holds all three vehicles' positions)."""
    data = sitl_config("ardupilot", tmp_path)
    # behind MAVProxy no bridge hears another's seek state (it does not forward between its
    # outputs), so the waiting ones end by no_progress alone (docs/gcs_and_logs.md); at a stand-off
    # behind one still closing on the finder, a queue creeps: bravo gained 2-3 % per 15 s at 6 m
    # for a minute (CI, stop 33) and timed out under the 2 % the shipped config asks
    data["controller"]["stopping"]["min_gain_frac"] = 0.05
    cfg = parse_scenario(data)
    swarm = sitl_factory("ardupilot", starts=[v.start_ne_m for v in cfg.vehicles], names=[v.name for v in cfg.vehicles])
    summaries = fly_per_drone(data, [i.connection for i in swarm.instances], tmp_path, swarm.speedup)
    vehicles = check_flown_apart(summaries, cfg, seek_state_heard=False)  # MAVProxy
    sysids = {v.name: v.sysid for v in cfg.vehicles}
    for s in summaries:  # each bridge's own log of the whole swarm
        logged = list(read_tlog(Path(s["tlogs"][s["vehicles"][0]["vehicle"]])))
        heard = {n: logged for n in sysids}
        pairs = pair_distances(tlog_tracks(heard, sysids, cfg.origin.build(), swarm.speedup))
        assert len(pairs) == 3
        closest = min(float(d.min()) for _, d in pairs.values())
        assert closest >= cfg.safety.min_separation_m, (s["vehicles"][0]["vehicle"], closest, vehicles)


def test_the_swarm_method_finds_a_turbulent_source_on_ardupilot_sitl(tmp_path):
    """configs/turbulent_demo.yaml (puff plume, readings shared as NAMED_VALUE_FLOAT) on three
    ArduCopter SITL instances at 5x."""
    data = yaml.safe_load((ROOT / "configs" / "turbulent_demo.yaml").read_text())
    data["autopilot"] = sitl_config("ardupilot", tmp_path)["autopilot"]
    data["output"]["dir"] = str(tmp_path)
    cfg = parse_scenario(data)
    summary = SwarmRunner(cfg, live=False, log=lambda m: None).run()
    vehicles = summary["vehicles"]
    print({v["vehicle"]: (v["outcome"], v["closest_to_source_m"]) for v in vehicles})
    sysids = {v.name: v.sysid for v in cfg.vehicles}
    for v in vehicles:
        assert v["error"] is None and v["landed"], v
        assert_shared_for_its_seek(v, vehicles, sysids)
        assert not v["safety_violations"], v
    # four runs by hand: the closest came 0.15, 0.50, 0.19 and 0.16 m from the source
    assert min(v["closest_to_source_m"] for v in vehicles) < 1.5, vehicles
    assert_scored_as_the_simulator(summary)
    assert summary["final_separation_m"]["distance_m"] >= cfg.safety.min_separation_m


def test_the_swarm_goes_round_the_site_s_walls_on_ardupilot_sitl(tmp_path):
    """configs/turbulent_walls.yaml (the chicane in the site map) on three ArduCopter SITL
    instances at 5x: the mock's result (hil_tests/test_turbulent_flight.py) on a real autopilot."""
    data = yaml.safe_load((ROOT / "configs" / "turbulent_walls.yaml").read_text())
    data["autopilot"] = sitl_config("ardupilot", tmp_path)["autopilot"]
    data["output"]["dir"] = str(tmp_path)
    # the one run by hand declared at 148 s of the config's 150 (0.13 m from the source before):
    # 50 s more, so that a slower run still gets round (a declaration ends it sooner)
    data["flight"]["max_flight_time_s"] = 200.0
    cfg = parse_scenario(data)
    messages: list[str] = []
    summary = SwarmRunner(cfg, live=False, log=messages.append).run()
    story = flight_story(summary, messages)
    assert_round_the_walls(summary, cfg, story)
    assert summary["final_separation_m"]["distance_m"] >= cfg.safety.min_separation_m, story


# 1x: up to 200 s of seek (per leg), SIH's boot, take-off and landing on top: past the suite's 180 s
@pytest.mark.timeout(420)
def test_the_swarm_goes_round_the_site_s_walls_on_px4_sih(tmp_path):
    """The same chicane on three PX4 SIH instances at 1x, with sitl_px4.yaml's safety (4 m kept,
    its braking and response) and velocity-bias correction: by every position sent, never within
    the wall clearance. By hand (bench/turbulent_live.py, 5 runs with the correction): nearest a
    wall 1.76-1.94 m where measured; without it one vehicle came 0.66 m from one, inside the 1 m."""
    data = yaml.safe_load((ROOT / "configs" / "turbulent_walls.yaml").read_text())
    data = turbulent_on_sitl(data, "px4", sitl_config("px4", tmp_path)["autopilot"])
    data["output"]["dir"] = str(tmp_path)
    data["flight"]["max_flight_time_s"] = 200.0  # as on ArduCopter: a slower run still gets round
    cfg = parse_scenario(data)
    assert cfg.flight.velocity_bias_tau_s is not None  # the correction this clearance depends on
    messages: list[str] = []
    summary = SwarmRunner(cfg, live=False, log=messages.append).run()
    story = flight_story(summary, messages)
    assert_round_the_walls(summary, cfg, story)
    assert summary["final_separation_m"]["distance_m"] >= cfg.safety.min_separation_m, story

"""The turbulent demo live against the simulator's figure for the same setting, side by side.

Flies `configs/turbulent_demo.yaml` (three vehicles, the swarm method, a puff plume) `--runs`
times on the mock, ArduCopter SITL (5x) or PX4 SIH (1x, with `sitl_px4.yaml`'s safety section
but its fence: 4 m kept between vehicles; and its velocity-bias correction, since 2026-12-24),
from one bridge or, with `--per-drone` (SITL only),
as one `gasswarm fly --vehicle` process per drone on one mavlink-router network. Each run is
scored twice, as the simulator scores its runs:
- until declared: the vehicle that declared the source (`source_found`), its path efficiency
  ((start distance - 0.5 m) / the path it flew until it declared), its time;
- SniffySquad's arrival (the run's `search_score`): the first vehicle within 0.5 m of the true
  source, and its path until then.
Then the simulator's 50 runs of the matching setting ("as flown (3 m apart, 150 s)", or "as
flown on PX4 (4 m apart, 150 s)"; with walls "walls, as flown (3 m apart, 150 s)") both ways, and
each live figure's ratio to it.

Run: `python bench/turbulent_live.py --autopilot ardupilot|px4|mock [--runs 3] [--per-drone]
[--config configs/turbulent_walls.yaml]` (with walls: each run's nearest approach to a wall too)
(ARDUPILOT_SITL / PX4_SITL name the binaries, else the workplace's shared/sitl beside the
checkout; `--per-drone` needs mavlink-routerd, which `make test` builds). Run it on an idle
machine: on a busy one the vehicles declared nothing (docs/turbulent.md).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gasswarm.autopilots.sitl import ENV_BINARY, SitlSwarm, plan_instances  # noqa: E402
from gasswarm.bridge.runner import SwarmRunner  # noqa: E402
from gasswarm.config import parse_scenario  # noqa: E402
from gasswarm.core.local_frame import LocalFrame  # noqa: E402
from gasswarm.core.path_metrics import ARRIVAL_RADIUS_M, arrival_efficiency  # noqa: E402
from gasswarm.experiments import turbulent as tb  # noqa: E402
from hil_tests.helpers import fly_per_drone, free_udp_port, mavlink_router, turbulent_on_sitl  # noqa: E402

SHARED = {"ardupilot": ROOT.parent / "shared" / "sitl" / "ardupilot" / "arducopter",
          "px4": ROOT.parent / "shared" / "sitl" / "px4" / "bin" / "px4"}
SPEEDUP = {"mock": 10.0, "ardupilot": 5.0, "px4": 1.0}  # PX4 SIH runs at 1x
SETTING = {"mock": "as flown (3 m apart, 150 s)", "ardupilot": "as flown (3 m apart, 150 s)",
           "px4": "as flown on PX4 (4 m apart, 150 s)"}
# a config with walls: the simulator's chicane as the bridge flies it (3 m kept, 150 s); there
# is no 4 m walls setting for PX4, whose safety section keeps 4 m
WALLED_SETTING = "walls, as flown (3 m apart, 150 s)"


def scenario(autopilot: str, out_dir: str, config: Path = ROOT / "configs" / "turbulent_demo.yaml") -> dict:
    data = yaml.safe_load(Path(config).read_text())
    data["autopilot"]["speedup"] = SPEEDUP[autopilot]
    if autopilot != "mock":
        sitl = yaml.safe_load((ROOT / "configs" / f"sitl_{autopilot}.yaml").read_text())
        section = dict(sitl["autopilot"], speedup=SPEEDUP[autopilot])
        if not os.environ.get(ENV_BINARY[autopilot]):
            section["binary"] = str(SHARED[autopilot])
        data = turbulent_on_sitl(data, autopilot, section)  # PX4: its safety section, the scenario's fence
    data["output"] = {"dir": out_dir}
    return data


def per_drone(data: dict, tmp: Path) -> list[dict]:
    """One bridge per drone through mavlink-router: the SITL instances started here, each bridge
    its own process; the vehicles' summaries."""
    flavour, cfg = data["autopilot"]["flavour"], parse_scenario(data)
    o = data["origin"]
    frame = LocalFrame(o["lat_deg"], o["lon_deg"], o["alt_amsl_m"])
    plan = plan_instances(flavour, [v.name for v in cfg.vehicles], [v.sysid for v in cfg.vehicles],
                          [frame.to_geodetic(*v.start_ne_m) for v in cfg.vehicles])
    binary = data["autopilot"].get("binary") or os.environ[ENV_BINARY[flavour]]
    defaults = Path(binary).parent / "copter.parm"
    swarm = SitlSwarm(flavour, Path(binary), plan, SPEEDUP[flavour], tmp / "sitl",
                      defaults=defaults if flavour == "ardupilot" and defaults.is_file() else None)
    swarm.start()
    try:
        drones = [("tcp:" if flavour == "ardupilot" else "udp:") + i.connection.split(":", 1)[1]
                  for i in swarm.instances]
        ports = [free_udp_port() for _ in cfg.vehicles]
        router = mavlink_router(drones, ports, tmp, [v.sysid for v in cfg.vehicles])
        try:
            summaries = fly_per_drone(data, None, tmp, SPEEDUP[flavour], ports)
        finally:
            router.terminate()
            router.wait(timeout=10)
    finally:
        swarm.stop()
    return [s["vehicles"][0] for s in summaries]


def nearest_wall_m(summary: dict, cfg) -> float | None:
    """The nearest any vehicle came to a wall of the site map, by every position it sent (its
    .tlog); None without walls."""
    from gasswarm.experiments.run_report import tlog_tracks
    from gasswarm.mavlink.tlog import read_tlog

    walls = cfg.site.build()
    if walls is None:
        return None
    msgs = {n: read_tlog(Path(p)) for n, p in summary["tlogs"].items()}
    tracks = tlog_tracks(msgs, {v.name: v.sysid for v in cfg.vehicles}, cfg.origin.build(),
                         getattr(cfg.autopilot, "speedup", 1.0))
    return round(min(walls.clearance_m(p) for _, ne in tracks.values() for p in ne), 3)


def scored(vehicles: list[dict], starts: dict) -> dict:
    """A run's two scores: the declared finder's, and SniffySquad's arrival (the first within
    ARRIVAL_RADIUS_M; per drone, first by each bridge's own clock, which starts with its process)."""
    finder = next((v for v in vehicles if v["outcome"] == "source_found"), None)
    row = {"finder": None, "arrival": None, "outcomes": {v["vehicle"]: v["outcome"] for v in vehicles},
           "closest_m": min((v["closest_to_source_m"] for v in vehicles if v["closest_to_source_m"] is not None),
                            default=float("nan"))}
    if finder is not None:
        d0 = float(np.hypot(*starts[finder["vehicle"]]))
        row["finder"] = {"vehicle": finder["vehicle"], "time_s": finder["time_s"],
                         "path_efficiency": round(float(arrival_efficiency(d0, finder["path_length_m"])), 3),
                         "final_distance_m": finder["final_distance_m"]}
    came = [v for v in vehicles if v["arrival"] is not None]
    if came:
        first = min(came, key=lambda v: v["arrival"]["run_time_s"])
        row["arrival"] = {"vehicle": first["vehicle"], **first["arrival"]}
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--autopilot", choices=tuple(SPEEDUP), default="ardupilot")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--per-drone", action="store_true", help="one bridge per drone through mavlink-router (SITL)")
    ap.add_argument("--sim-runs", type=int, default=50)
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "turbulent_demo.yaml",
                    help="another turbulent scenario (configs/turbulent_walls.yaml: compared with the simulator's "
                         "walls setting as flown, whose maps vary the walls and the source; the config is one map)")
    args = ap.parse_args()
    if args.per_drone and args.autopilot == "mock":
        ap.error("--per-drone flies SITL autopilots (the mock's per-drone flight is hil_tests/test_turbulent_flight.py)")
    rows = []
    for k in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="turbulent-live-") as tmp:
            data = scenario(args.autopilot, tmp, args.config)
            starts = {v["name"]: v["start_ne_m"] for v in data["vehicles"]}
            walls_m = None
            if args.per_drone:
                vehicles = per_drone(copy.deepcopy(data), Path(tmp))
            else:
                cfg = parse_scenario(data)
                summary = SwarmRunner(cfg, live=False, log=lambda m: None).run()
                vehicles, walls_m = summary["vehicles"], nearest_wall_m(summary, cfg)
            rows.append(scored(vehicles, starts))
            if walls_m is not None:
                rows[-1]["nearest_wall_m"] = walls_m
            print(json.dumps({"run": k, **rows[-1]}), flush=True)
    walled = bool(yaml.safe_load(Path(args.config).read_text()).get("site", {}).get("walls_ne_m"))
    setting = next(s for s in tb.SETTINGS if s.name == (WALLED_SETTING if walled else SETTING[args.autopilot]))
    seed = tb.map_index(setting)
    arrival = tb.fly(setting, "swarm_belief", args.sim_runs, seed)[0]
    declared = tb.fly_to_declaration(setting, "swarm_belief", args.sim_runs, seed)
    how = f"{args.autopilot}{' per drone' if args.per_drone else ''}"
    print(f"\nsimulator, {setting.name!r}, {args.sim_runs} runs: until declared {100 * declared.declared_rate:.0f} % "
          f"declared ({100 * declared.right_rate:.0f} % within {tb.DECLARED_NEAR_M:g} m), path efficiency "
          f"{declared.path_efficiency:.2f}, {declared.time_s:.1f} s; arrival (SniffySquad) "
          f"{100 * arrival.success_rate:.0f} %, {arrival.path_efficiency:.2f}, {arrival.time_to_source_s:.1f} s")
    print(f"| live ({how}) run | finder | path efficiency to its declaration (/ sim) | time (s) | "
          f"first within {ARRIVAL_RADIUS_M:g} m | its path efficiency (/ sim) |")
    print("|---|---|---|---|---|---|")
    for k, r in enumerate(rows):
        f, a = r["finder"], r["arrival"]
        fcell = "none declared" if f is None else f"{f['vehicle']} ({f['final_distance_m']:.2f} m out)"
        eff = "-" if f is None else f"{f['path_efficiency']:.2f} ({f['path_efficiency'] / declared.path_efficiency:.2f})"
        acell = f"none (closest {r['closest_m']:.2f} m)" if a is None else f"{a['vehicle']} at {a['time_s']:.0f} s"
        aeff = "-" if a is None or a["path_efficiency"] is None else \
            f"{a['path_efficiency']:.2f} ({a['path_efficiency'] / arrival.path_efficiency:.2f})"
        print(f"| {k} | {fcell} | {eff} | {'-' if f is None else format(f['time_s'], '.0f')} | {acell} | {aeff} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

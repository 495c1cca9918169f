"""The ceiling of real autopilots on this machine: N SITL instances (ArduCopter SITL or PX4 SIH),
started by the runner and flown from one bridge at 1x, for growing N, side by side in one run.

The swarm stands in rows across the plume, 3 m apart across it (the separation kept: 2 m plus the
1 m buffer) and 6 m along it, downwind of the source, inside the shipped fence. Reported per
size: wall time, the outcomes, errors, safety violations, setpoint-stream gaps (silent longer
than half the autopilot's setpoint timeout), link losses, the closest pair over the whole run
by the autopilots' own positions in the .tlogs, the load average, and the CPU of the bridge
(this process) and of the autopilots (its children). A size holds if every vehicle ends
`source_found` / `held_off` / `no_progress`, with no error, violation, stream gap or link loss,
and no two came closer than min_separation_m; the ceiling is the largest size that holds below
the first that does not.

Run: `python bench/sitl_ceiling.py [--flavour ardupilot|px4] [--sizes 10,20,30,40]`
(ARDUPILOT_SITL / PX4_SITL name the binaries, else the workplace's shared/sitl beside the checkout).
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import yaml

from gasswarm.autopilots.sitl import ENV_BINARY
from gasswarm.bridge.mission import AT_SOURCE
from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario
from gasswarm.config.base import ConfigError
from gasswarm.experiments.run_report import pair_distances, tlog_tracks
from gasswarm.mavlink.tlog import read_tlog

ROOT = Path(__file__).resolve().parents[1]
SHARED = {"ardupilot": ROOT.parent / "shared" / "sitl" / "ardupilot" / "arducopter",
          "px4": ROOT.parent / "shared" / "sitl" / "px4" / "bin" / "px4"}
DEFAULT_SIZES = {"ardupilot": "10,20,30,40", "px4": "5,10,15"}
ACROSS_M, ALONG_M, FIRST_ROW_E_M = 3.0, 6.0, 28.0


def scenario(flavour: str, n: int, out_dir: str) -> dict:
    data = yaml.safe_load((ROOT / "configs" / f"sitl_{flavour}.yaml").read_text())
    per_row = 5 if n <= 10 else 8  # inside the shipped fence (a 40 m circle about (0, 20))
    starts = [(ACROSS_M * (k % per_row - (per_row - 1) / 2), FIRST_ROW_E_M + ALONG_M * (k // per_row))
              for k in range(n)]
    data["vehicles"] = [{"name": f"v{k:02d}", "sysid": k + 1, "start_ne_m": list(s)} for k, s in enumerate(starts)]
    data["autopilot"]["speedup"] = 1.0
    if not os.environ.get(ENV_BINARY[flavour]):  # else the runner finds it there (autopilots/sitl.find_binary)
        data["autopilot"]["binary"] = str(SHARED[flavour])
    data["flight"]["max_flight_time_s"] = 90.0
    data["output"]["dir"] = out_dir
    return data


def fly(flavour: str, n: int, out_dir: str) -> dict:
    cfg = parse_scenario(scenario(flavour, n, out_dir))
    own0, kids0 = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.monotonic()
    summary = SwarmRunner(cfg, live=False, log=lambda m: None).run()
    wall_s = time.monotonic() - start
    load = os.getloadavg()[0]
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = lambda a, b: (b.ru_utime + b.ru_stime - a.ru_utime - a.ru_stime) / wall_s  # noqa: E731 - cores
    vehicles = summary["vehicles"]
    sysids = {v.name: v.sysid for v in cfg.vehicles}
    logged = {name: list(read_tlog(Path(p))) for name, p in summary["tlogs"].items()}
    pairs = pair_distances(tlog_tracks(logged, sysids, cfg.origin.build(), 1.0))
    closest = min((float(d.min()) for _, d in pairs.values()), default=float("nan"))
    outcomes: dict[str, int] = {}
    for v in vehicles:
        outcomes[v["outcome"]] = outcomes.get(v["outcome"], 0) + 1
    row = {"vehicles": n, "wall_s": round(wall_s, 1), "outcomes": outcomes,
           "errors": sum(v["error"] is not None for v in vehicles),
           "violations": sum(sum(v["safety_violations"].values()) for v in vehicles),
           "stream_gaps": sum(v["link_counters"]["stream_gaps"] for v in vehicles),
           "link_losses": sum(v["link_losses"] for v in vehicles),
           "closest_m": round(closest, 2), "load_avg_1min": round(load, 1),
           "bridge_cores": round(cpu(own0, own), 2), "autopilot_cores": round(cpu(kids0, kids), 2),
           "first_error": next((v["error"] for v in vehicles if v["error"]), None)}
    row["holds"] = (row["errors"] == 0 and row["violations"] == 0 and row["stream_gaps"] == 0
                    and row["link_losses"] == 0 and closest >= cfg.safety.min_separation_m
                    and all(o in AT_SOURCE or o == "no_progress" for o in outcomes))
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot")
    ap.add_argument("--sizes", default=None, help="comma-separated vehicle counts (default per flavour)")
    ap.add_argument("--out", default=None, help="keep the run directories here (default: a temporary one)")
    args = ap.parse_args()
    sizes = [int(s) for s in (args.sizes or DEFAULT_SIZES[args.flavour]).split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            try:
                row = fly(args.flavour, n, args.out or tmp)
            except ConfigError as e:  # more instances than the flavour's port layout takes
                print(f"{n} vehicles: {e}", flush=True)
                break
            rows.append(row)
            print(row, flush=True)
    print(f"\n{args.flavour} at 1x, one bridge | " + " | ".join(
        ["vehicles", "wall s", "outcomes", "errors", "violations", "stream gaps", "link losses", "closest m",
         "load avg", "bridge cores", "autopilot cores", "holds"]))
    for r in rows:
        outs = ", ".join(f"{k} {v}" for k, v in sorted(r["outcomes"].items()))
        print(" | ".join(str(x) for x in (r["vehicles"], r["wall_s"], outs, r["errors"], r["violations"],
                                          r["stream_gaps"], r["link_losses"], r["closest_m"], r["load_avg_1min"],
                                          r["bridge_cores"], r["autopilot_cores"], r["holds"])))
    holding = [r["vehicles"] for r in rows if r["holds"]]
    first_bad = next((r["vehicles"] for r in rows if not r["holds"]), None)
    ceiling = max((n for n in holding if first_bad is None or n < first_bad), default=None)
    print(f"\nceiling: {ceiling} vehicles" + (f" (first that did not hold: {first_bad})" if first_bad else
                                              " (every size held: the ceiling is above the largest tried)"))


if __name__ == "__main__":
    main()

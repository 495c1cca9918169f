"""The mock against the real autopilot: one scenario flown side by side in one run.

Flies configs/sitl_<flavour>.yaml (the demo's three starts) on
- the mock with the ideal vehicle response (quick, no dead time: the mock before calibration),
- the mock with the response fitted to that SITL (sim/vehicle_dynamics.py),
- the SITL itself (ArduCopter SITL or PX4 SIH: $ARDUPILOT_SITL / $PX4_SITL, or --binary),
and prints per vehicle the path length, seek time and final distance with each mock's ratio
to SITL (target: calibrated mock within 15 % of SITL on path length and seek time). `--solo`
flies each start alone instead: in the swarm, which vehicle reaches the source first (and
which waits at its stand-off) can differ between two flights, and then seek times compare a
wait with a find; alone, they compare the vehicle's response. `--fit`
also fits the response model to the SITL flight's log (dead time, tau, acceleration, jerk)
and prints it. The controllers can be compared the same way with --controller.

Run: `python bench/mock_vs_sitl.py --flavour ardupilot [--speedup 5] [--fit]`
     `python bench/mock_vs_sitl.py --flavour px4 --speedup 1 [--solo]`
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import yaml

from gasswarm.bridge.outputs.flight_log import read_log
from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario
from gasswarm.autopilots.dynamics import MultirotorDynamics
from gasswarm.core.response import ResponseModel

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = {
    "vector_sum": {"kind": "vector_sum", "speed_mps": 2.0},
    "eq1": {"kind": "vector_sum", "speed_mps": 2.0, "lead_s": 0.0, "turn_speed_frac": 1.0,
            "scale_time_s": 0.0},
    "source_estimator": {"kind": "source_estimator", "speed_mps": 2.0},
    "policy": {"kind": "policy", "speed_mps": 2.0},
}


def scenario(flavour: str, autopilot: dict, controller: str, out_dir: str) -> dict:
    data = yaml.safe_load((ROOT / "configs" / f"sitl_{flavour}.yaml").read_text())
    stopping = data["controller"].get("stopping")
    data["controller"] = dict(CONTROLLERS[controller])
    if stopping:
        data["controller"]["stopping"] = stopping
    data["autopilot"] = autopilot
    data["output"]["dir"] = out_dir
    return data


def fly(data: dict, solo: bool = False) -> dict:
    if solo:  # each start on its own: the ones before it are not in its way
        out = {}
        for k in range(len(data["vehicles"])):
            one = fly({**data, "vehicles": data["vehicles"][k:k + 1]})
            out.update({n: r for n, r in one.items() if not n.startswith("_")})
            out.setdefault("_logs", []).append(one["_log"])
        return out
    summary = SwarmRunner(parse_scenario(data), live=False, log=lambda m: None).run()
    starts = {v["name"]: v["start_ne_m"] for v in data["vehicles"]}
    source = summary["source_ne_m"]
    out = {}
    for v in summary["vehicles"]:
        straight = math.dist(starts[v["vehicle"]], source)
        out[v["vehicle"]] = {"outcome": v["outcome"], "path_m": v["path_length_m"], "time_s": v["time_s"],
                             "final_m": v["final_distance_m"],
                             "efficiency": round(straight / v["path_length_m"], 3) if v["path_length_m"] else None}
    out["_log"] = summary["flight_log"]
    out["_logs"] = [summary["flight_log"]]
    return out


def fit_response(log_paths: list[str]) -> tuple[ResponseModel, float]:
    """Least squares over a grid: the ResponseModel whose velocity, fed the logged commands,
    best follows the logged velocity (over the ground: the link takes an autopilot's velocity
    bias out); and its rms error (m/s)."""
    rows = [r for path in log_paths for r in read_log(Path(path))]
    best = (math.inf, None)
    grid = itertools.product((0.0, 0.05, 0.1, 0.2, 0.3), (0.3, 0.5, 0.7, 1.0, 1.4, 2.0), (1.5, 2.5, 3.0, 5.0),
                             (3.0, 5.0, 8.0, None))
    series = []
    for name in sorted({r["vehicle"] for r in rows}):  # one flight per vehicle name
        mine = [r for r in rows if r["vehicle"] == name]
        series.append((np.array([r["t_s"] for r in mine]), np.array([[r["cmd_vn_mps"], r["cmd_ve_mps"]] for r in mine]),
                       np.array([[r["vel_n_mps"], r["vel_e_mps"]] for r in mine])))
    for dead, tau, accel, jerk in grid:
        model = ResponseModel(tau, accel, jerk, dead)
        err = [_replay(model, t, c, v) for t, c, v in series]
        rms = math.sqrt(float(np.mean(np.concatenate(err))))
        if rms < best[0]:
            best = (rms, model)
    return best[1], best[0]


def _replay(model: ResponseModel, t, cmd, vel, dt=0.02) -> np.ndarray:
    dyn = MultirotorDynamics.responding_like(model)
    dyn.pos_ned_m = np.array([0.0, 0.0, -5.0])
    dyn.vel_ned_mps = np.array([vel[0, 0], vel[0, 1], 0.0])
    out, now = [], t[0]
    for i in range(1, len(t)):
        while now < t[i] - 1e-9:
            dyn.step(np.array([cmd[i - 1, 0], cmd[i - 1, 1], 0.0]), dt)
            now += dt
        out.append(float(np.sum((dyn.vel_ned_mps[:2] - vel[i]) ** 2)))
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot")
    ap.add_argument("--speedup", type=float, default=None, help="default: 5 for ArduPilot, 1 for PX4 SIH")
    ap.add_argument("--binary", default=None, help="the SITL executable (default: $ARDUPILOT_SITL / $PX4_SITL, PATH)")
    ap.add_argument("--controller", choices=sorted(CONTROLLERS), default="vector_sum")
    ap.add_argument("--fit", action="store_true", help="fit the response model to the SITL flight")
    ap.add_argument("--solo", action="store_true", help="fly each start alone (no queue at the source)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    speedup = args.speedup or (5.0 if args.flavour == "ardupilot" else 1.0)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, autopilot in (("mock (ideal)", {"kind": "mock", "flavour": args.flavour, "speedup": speedup,
                                                   "ekf_ready_s": 3.0, "response": "ideal"}),
                                 ("mock (calibrated)", {"kind": "mock", "flavour": args.flavour, "speedup": speedup,
                                                        "ekf_ready_s": 3.0, "response": "sitl"}),
                                 ("SITL", {"kind": "sitl", "flavour": args.flavour, "speedup": speedup,
                                           "binary": args.binary})):
            results[label] = fly(scenario(args.flavour, autopilot, args.controller, tmp), args.solo)
        fitted = fit_response(results["SITL"]["_logs"]) if args.fit else None
    if args.json:
        print(json.dumps({k: {n: r for n, r in v.items() if not n.startswith("_")} for k, v in results.items()},
                         indent=2))
        return
    print(f"{args.flavour}, speed-up {speedup:g}, controller {args.controller}{', each alone' if args.solo else ''}")
    print(f"{'vehicle':>8} {'flown on':>18} {'outcome':>13} {'path m':>7} {'eff':>5} {'seek s':>7} {'final m':>7}"
          f" {'path/SITL':>9} {'seek/SITL':>9}")
    for name in (n for n in results["SITL"] if not n.startswith("_")):
        sitl = results["SITL"][name]
        for label, res in results.items():
            r = res[name]
            ratio = (f"{r['path_m'] / sitl['path_m']:9.2f} {r['time_s'] / sitl['time_s']:9.2f}"
                     if label != "SITL" else f"{'':>9} {'':>9}")
            print(f"{name:>8} {label:>18} {r['outcome']:>13} {r['path_m']:7.1f} {r['efficiency']:5.2f} "
                  f"{r['time_s']:7.1f} {r['final_m']:7.2f} {ratio}")
    if fitted:
        model, rms = fitted
        print(f"fitted response of this SITL: dead {model.dead_s:g} s, tau {model.tau_s:g} s, "
              f"accel {model.max_accel_mps2:g} m/s^2, jerk {model.max_jerk_mps3} m/s^3 (rms {rms:.3f} m/s)")


if __name__ == "__main__":
    main()

"""How often two of the swarm method's robots each take itself for the one to search the
likeliest place, near each other (each nearest the place of its own posterior, committed): the
simulator's count of what the mock showed live (docs/turbulent.md, Live).

Run: `python bench/turbulent_leaders.py [--settings "A;B"] [--seeds 0,50] [--near-m 4.5]`: for
each setting and seed (50 runs, the experiment's maps), the runs in which two such robots were
within --near-m of each other, those where it lasted over 5 s, and the mean time it lasted.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gasswarm.batchsim.turbulent_world import TurbulentWorld  # noqa: E402
from gasswarm.experiments import turbulent as tb  # noqa: E402


def two_leaders_s(setting, seed: int, runs: int, near_m: float) -> np.ndarray:
    """(runs,) seconds each run had two committed robots nearest their own likeliest places
    within near_m of each other, flown until a robot declares the source (as the bridge flies)."""
    world = TurbulentWorld(setting, runs, np.random.default_rng(seed), end_on_arrival=False)
    ctl = tb.build_controller("swarm_belief", setting)
    both_s = np.zeros(runs)
    while not world.over:
        obs = world.observe()
        cmd = ctl.decide_batch(obs)
        lead = ctl.searching & ~world.ended[:, None]
        apart = np.linalg.norm(obs.pos_ne_m[:, :, None] - obs.pos_ne_m[:, None, :], axis=-1)
        pair = lead[:, :, None] & lead[:, None, :] & (apart < near_m) & ~np.eye(apart.shape[-1], dtype=bool)
        both_s += pair.any(axis=(1, 2)) * obs.dt_s
        world.ended |= ctl.declaring.any(axis=1)
        world.step(cmd.vel_ne_mps)
    return both_s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--settings", default="as flown (3 m apart, 150 s);as flown on PX4 (4 m apart, 150 s)",
                    help="';'-separated (the names hold commas)")
    ap.add_argument("--seeds", default="0,50")
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--near-m", type=float, default=4.5)
    args = ap.parse_args()
    by_name = {s.name: s for s in tb.SETTINGS}
    print(f"| setting | seed | runs with two searchers within {args.near_m:g} m | over 5 s | mean time (s) |")
    print("|---|---|---|---|---|")
    for name in args.settings.split(";"):
        if name not in by_name:
            ap.error(f"--settings: {name!r} is not a setting ({'; '.join(by_name)})")
        setting = by_name[name]
        for seed in (int(s) for s in args.seeds.split(",")):
            t = two_leaders_s(setting, seed + tb.map_index(setting), args.runs, args.near_m)
            mean = f"{t[t > 0].mean():.1f}" if (t > 0).any() else "-"
            print(f"| {name} | {seed} | {(t > 0).sum()}/{args.runs} | {(t > 5).sum()} | {mean} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

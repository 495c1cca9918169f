"""What a hit says in the experiment's puff plume: how likely one is, and its level, by distance
downwind of the source and across the wind (the figures behind SourceBelief's level term,
docs/turbulent.md, "A hit's level").

Run: `python bench/puff_levels.py [--setting "wind 1.0 m/s"] [--seconds 100]`: the setting's 20
plumes, each sampled at points on and beside its axis every 0.25 s (after its warm-up), with the
sensors' noise; a hit is above the experiment's threshold. Prints, per distance downwind, P(hit)
and the median (standard deviation) of a hit's natural log-level at each distance across, and
the median level times (distance + 0.3 m) on the axis: constant where the level falls as 1 /
distance.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gasswarm.batchsim.turbulent_world import TurbulentWorld  # noqa: E402
from gasswarm.experiments import turbulent as tb  # noqa: E402

DOWNWIND_M = (-1.0, 0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 14.0, 18.0, 24.0, 30.0)
ACROSS_M = (0.0, 1.0, 2.0, 3.0, 4.0)
DT_S = 0.25


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--setting", default="wind 1.0 m/s")
    ap.add_argument("--seconds", type=float, default=100.0)
    args = ap.parse_args()
    by_name = {s.name: s for s in tb.SETTINGS}
    if args.setting not in by_name:
        ap.error(f"--setting: {args.setting!r} is not a setting ({'; '.join(by_name)})")
    setting = by_name[args.setting]
    threshold = tb.controller_params("swarm_belief", setting)["threshold"]
    world = TurbulentWorld(setting, 20, np.random.default_rng(7))
    x, y = np.meshgrid(DOWNWIND_M, ACROSS_M, indexing="ij")
    # the experiment's wind blows towards +east: downwind is east, across is north
    points = world.sources[:, None, None, :] + np.stack([y, x], axis=-1)[None]
    hits = np.zeros(x.shape)
    logs = [[[] for _ in ACROSS_M] for _ in DOWNWIND_M]
    steps = int(args.seconds / DT_S)
    for _ in range(steps):
        c = world.plume.concentration(points.reshape(len(points), -1, 1, 2), 0.0)[..., 0].reshape(points.shape[:-1])
        c = c + world.rng.normal(0.0, setting.noise_sigma, c.shape)
        hit = c > threshold
        hits += hit.sum(axis=0)
        for i in range(len(DOWNWIND_M)):
            for j in range(len(ACROSS_M)):
                logs[i][j] += list(np.log(c[:, i, j][hit[:, i, j]]))
        world.plume.advance(DT_S)
    n = steps * len(points)
    print(f"{args.setting}: threshold {threshold:g}, {len(points)} plumes x {args.seconds:g} s")
    print("downwind m | " + " | ".join(f"across {a:g} m: P(hit), log-level" for a in ACROSS_M)
          + " | axis median x (d + 0.3 m)")
    for i, d in enumerate(DOWNWIND_M):
        cells = []
        for j in range(len(ACROSS_M)):
            lv = logs[i][j]
            cells.append(f"{hits[i, j] / n:.2f}, " + (f"{np.median(lv):.2f} ({np.std(lv):.2f})" if len(lv) > 10 else "-"))
        axis = f"{np.exp(np.median(logs[i][0])) * (d + 0.3):.0f}" if len(logs[i][0]) > 10 and d >= 0 else "-"
        print(f"{d:g} | " + " | ".join(cells) + f" | {axis}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

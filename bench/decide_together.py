"""What a decision costs alone and with others of its kind (controllers/decide_together.py),
side by side in one run: the demo's controller (vector-sum with its lead and stopping rule), N
vehicles on made-up frames (a gradient, noise, a heading), each tick decided one vehicle at a
time and then in one call, the same frames for both.

Run: `python bench/decide_together.py [--sizes 1,10,100,250] [--ticks 40]` (us per decision)."""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import numpy as np
import yaml

from gasswarm.config import parse_scenario
from gasswarm.controllers.decide_together import decide_together
from gasswarm.core.sensor_frame import SensorFrame
from gasswarm.core.vehicle_state import VehicleState

ROOT = Path(__file__).resolve().parents[1]


def ticks_for(geometry, n: int, ticks: int, rng) -> list:
    out = []
    for k in range(ticks):
        frames, states = [], []
        for i in range(n):
            v = 100.0 + rng.random(geometry.count) + np.linspace(0.0, 3.0, geometry.count)
            frames.append(SensorFrame(k * 0.1, v, v, np.ones(geometry.count, dtype=bool), geometry))
            states.append(VehicleState(k * 0.1, np.array([30.0 - 0.15 * k + i, 0.1 * np.sin(k / 5), -5.0]),
                                       np.array([-1.5, 0.1, 0.0]), 5.0, 0.3, True, "GUIDED"))
        out.append((frames, states))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="1,10,100,250")
    p.add_argument("--ticks", type=int, default=40)
    args = p.parse_args()
    cfg = parse_scenario(yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text()), "demo")
    geometry = cfg.sensors.build_geometry()
    rng = np.random.default_rng(0)
    print(f"{'vehicles':>8} {'alone us':>9} {'together us':>12} {'ratio':>6}")
    for n in (int(s) for s in args.sizes.split(",")):
        ticks = ticks_for(geometry, n, args.ticks, rng)
        together = [cfg.controller.build(geometry) for _ in range(n)]
        alone = copy.deepcopy(together)
        t0 = time.thread_time()
        for frames, states in ticks:
            for c, f, s in zip(alone, frames, states):
                c.decide(f, s)
        t_alone = (time.thread_time() - t0) / (args.ticks * n) * 1e6
        t0 = time.thread_time()
        for frames, states in ticks:
            decide_together(together, frames, states)
        t_together = (time.thread_time() - t0) / (args.ticks * n) * 1e6
        print(f"{n:>8} {t_alone:>9.0f} {t_together:>12.0f} {t_alone / t_together:>6.1f}", flush=True)


if __name__ == "__main__":
    main()

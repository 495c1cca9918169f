"""What one SafetyEnvelope.apply costs where the fence binds and where it does not, side by side
in one run: the demo's limits, 3 neighbours, the demo's 40 m circle and a 30-degree corner.
Every edge is solved at once (core/halfplanes.py), which costs only near a fence.
Run: `python bench/envelope_cost.py [--calls 3000] [--repeats 5]` (median of the repeats, us)."""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from gasswarm.bridge.safety_envelope import SafetyEnvelope
from gasswarm.core.envelope_limits import EnvelopeLimits
from gasswarm.core.geofence import CircleFence, PolygonFence

NEIGHBOURS = np.array([[5.0, 20.0, -5.0], [-4.0, 25.0, -5.0], [30.0, 0.0, -5.0]])
T = math.tan(math.radians(15.0))
CASES = (  # (name, fence, position NE, wanted velocity NE)
    ("no fence", None, (0.0, 20.0), (3.0, 0.5)),
    ("circle, far from it", CircleFence((0.0, 20.0), 40.0), (0.0, 20.0), (3.0, 0.5)),
    ("circle, 1.5 m inside, heading out", CircleFence((0.0, 20.0), 40.0), (0.0, 58.5), (0.5, 3.0)),
    ("30-degree corner, 5 m from its vertex", PolygonFence(((0.0, 0.0), (-200.0, -200.0 * T), (-200.0, 200.0 * T))),
     (-5.0, 0.0), (3.0, 0.0)),
)


def cost_us(fence, pos_ne, wanted_ne, calls: int) -> float:
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=3.0, max_accel_mps2=6.0, min_separation_m=2.0, fence=fence,
                                        alt_min_m=2.0, alt_max_m=15.0), own_id=1)
    env.reset(np.zeros(3))
    pos, wanted = np.array([*pos_ne, -5.0]), np.array([*wanted_ne, 0.0])
    t = time.perf_counter()
    for _ in range(calls):
        env.apply(wanted, pos, 5.0, NEIGHBOURS, 0.1)
    return (time.perf_counter() - t) / calls * 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--calls", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    base = None
    print(f"{'case':<40} {'us per apply':>12} {'x no fence':>10}")
    for name, fence, pos, wanted in CASES:
        us = statistics.median(cost_us(fence, pos, wanted, args.calls) for _ in range(args.repeats))
        base = base or us
        print(f"{name:<40} {us:>12.0f} {us / base:>10.2f}")


if __name__ == "__main__":
    main()

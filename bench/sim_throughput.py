"""Robot-steps per second of the batch simulator against a plain per-robot Python loop of the
same model, measured side by side in one run.

One robot-step = sense 6 sensors (with noise) + ranging (d_min, theta_min) + the vector-sum
decision + the move with obstacle, robot-robot and map collision checks. Each episode is a
50 m x 50 m map with 20 obstacles (radius 2 m) and up to 10 robots, so 10,000 robots run as
1,000 episodes of 10 robots. Run: `python bench/sim_throughput.py [--quick] [--repeats 5]`.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.core.batch import BatchObservation
from gasswarm.controllers.vector_sum import VectorSumController
from gasswarm.batchsim.simulator import BatchSimulator
from gasswarm.batchsim.loop_simulator import LoopSimulator, loop_rollout
from gasswarm.fields.plumes import SqrtDistancePlume


SENSORS, OBSTACLES = 6, 20


def world(cls, robots: int, seed: int = 0):
    per_env = min(robots, 10)
    envs = robots // per_env
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(np.arange(5), np.arange(2), indexing="ij"), -1).reshape(-1, 2)[:per_env]
    start = 5.0 + 2.0 * grid[None].astype(float) + rng.uniform(0, 0.5, (envs, per_env, 2))
    obstacles = np.concatenate([rng.uniform(20, 48, (envs, OBSTACLES, 2)), np.full((envs, OBSTACLES, 1), 2.0)], -1)
    layout = SensorGeometry.ring(SENSORS, 0.25).positions_body_m
    plume = SqrtDistancePlume(source_ne_m=(40.0, 40.0))
    sim = cls(plume, start, layout, obstacles, robot_radius_m=0.3, noise_sigma=2.0,
              map_bounds_m=(0.0, 50.0, 0.0, 50.0), rng=np.random.default_rng(seed + 1))
    return sim, layout


def batch_rate(robots: int, min_time_s: float) -> float:
    sim, layout = world(BatchSimulator, robots)
    ctl = VectorSumController(SensorGeometry(layout))
    valid = None
    steps, t0 = 0, time.perf_counter()
    while True:
        values = sim.sense()
        valid = np.ones(values.shape, bool) if valid is None else valid
        sim.ranging()
        cmd = ctl.decide_batch(BatchObservation(values, valid, sim.basis_ned(), sim.pos, sim.dt_s))
        sim.step(cmd.vel_ne_mps)
        steps += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= min_time_s and steps >= 3:
            return robots * steps / elapsed


def loop_rate(robots: int, min_time_s: float) -> float:
    sim, layout = world(LoopSimulator, robots)
    ctls = [[VectorSumController(SensorGeometry(layout)) for _ in range(sim.n_robots)] for _ in range(sim.n_envs)]
    steps, t0 = 0, time.perf_counter()
    while True:
        sim.ranging()
        loop_rollout(sim, ctls, 1)
        steps += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= min_time_s and steps >= 2:
            return robots * steps / elapsed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="shorter timing windows")
    p.add_argument("--repeats", type=int, default=5, help="batch and loop windows, alternated (default 5)")
    args = p.parse_args()
    window = 0.5 if args.quick else 1.0
    print(f"{'robots':>8} {'layout':>11} {'batch robot-steps/s':>22} {'loop robot-steps/s':>18} {'ratio':>7} "
          f"{'paired ratios':>15}")
    for robots in (1, 100, 10_000):
        per_env = min(robots, 10)
        # alternate the two, so that a neighbour's load on the shared cores hits both alike
        pairs = [(batch_rate(robots, window), loop_rate(robots, window)) for _ in range(args.repeats)]
        b, lp = (float(np.median(x)) for x in zip(*pairs))
        ratios = [x / y for x, y in pairs]
        print(f"{robots:>8} {f'{robots // per_env} x {per_env}':>11} {b:>22,.0f} {lp:>18,.0f} {b / lp:>6.1f}x "
              f"{f'{min(ratios):.0f}-{max(ratios):.0f}x':>15}", flush=True)
    print(f"medians of {args.repeats} windows of {window} s each; paired ratios: each batch window over the loop "
          "window after it")


if __name__ == "__main__":
    main()

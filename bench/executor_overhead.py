"""What Ray costs per task, against running the same tasks here: `gasswarm experiment sensors`
in this process, in a pool of 2 processes and on a Ray of 2 CPUs started here, side by side in
one run, each task timed inside its worker. Also the round trip of an empty Ray task, and (for
the estimate of rl-safety on a cluster in docs/cluster.md) one held-out evaluation of the
shipped policy on rl-safety's slowest setting.

    python bench/executor_overhead.py [--episodes 200] [--eval-episodes 1000]

Run it on an idle machine: the figures are wall times."""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from gasswarm.experiments import sensor_count as sc
from gasswarm.experiments.executors import Task
from gasswarm.experiments.executors.local import InProcessExecutor, PoolExecutor
from gasswarm.experiments.executors.ray_cluster import RayExecutor


def timed(fn, args: tuple):
    """fn(*args), with how long it took where it ran."""
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0, os.getpid()


def sensor_tasks(settings: sc.Settings) -> list[Task]:
    """The experiment's own tasks, each timed where it runs."""
    return [Task(t.label, timed, (t.fn, t.args)) for t in sc.row_tasks(settings)]


def measure(executor, tasks: list[Task]) -> dict:
    t0 = time.perf_counter()
    out = executor.map(tasks)
    wall = time.perf_counter() - t0
    work = sum(s for _, s, _ in out)
    cpus = executor.workers
    return {"rows": [r.public() for r, _, _ in out], "wall_s": wall, "work_s": work, "cpus": cpus,
            "longest_s": max(s for _, s, _ in out),
            # the CPU time a task costs beyond its own work: starting workers, shipping, and CPUs
            # idle at the end behind the longest task (the N=500 live row), which no backend avoids
            "overhead_per_task_s": (cpus * wall - work) / len(tasks)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=sc.Settings().episodes)
    ap.add_argument("--eval-episodes", type=int, default=1000)
    a = ap.parse_args()
    settings = dataclasses.replace(sc.Settings(), episodes=a.episodes)
    tasks = sensor_tasks(settings)
    print(f"gasswarm experiment sensors: {len(tasks)} tasks (episodes {a.episodes})")
    here = measure(InProcessExecutor(), tasks)
    with PoolExecutor(2) as pool:
        pooled = measure(pool, tasks)
    t0 = time.perf_counter()
    ray_ex = RayExecutor(num_cpus=2)
    start_s = time.perf_counter() - t0
    with ray_ex:
        on_ray = measure(ray_ex, tasks)
        n = 200
        t0 = time.perf_counter()
        ray_ex.map([Task("empty", pow, (2, 2))] * n)
        empty_ms = (time.perf_counter() - t0) / n * 1e3
    assert pooled["rows"] == here["rows"] and on_ray["rows"] == here["rows"], "the backends disagree"
    print("| backend | CPUs | wall s | task work s | longest task s | speed-up | CPU s per task beyond its work |")
    print("|---|---|---|---|---|---|---|")
    for name, m in (("in-process", here), ("process pool", pooled), ("Ray, local head", on_ray)):
        print(f"| {name} | {m['cpus']} | {m['wall_s']:.1f} | {m['work_s']:.1f} | {m['longest_s']:.1f} | "
              f"{here['wall_s'] / m['wall_s']:.2f} | {m['overhead_per_task_s']:.3f} |")
    print(f"Ray: started in {start_s:.1f} s; an empty task's round trip {empty_ms:.2f} ms (200 in a map); Ray's wall "
          f"time beyond the pool's, per task: {(on_ray['wall_s'] - pooled['wall_s']) / len(tasks):.3f} s; the rows of all "
          "three are identical")
    from gasswarm.experiments.evaluate import evaluate
    from gasswarm.experiments.rl import CROWD

    t0 = time.perf_counter()
    evaluate("policy", dataclasses.replace(CROWD, shield=True), episodes=a.eval_episodes, seed=0)
    print(f"one rl-safety evaluation (shipped policy, 30 robots, 20 obstacles, mu 0.4, shield on, "
          f"{a.eval_episodes} maps): {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()

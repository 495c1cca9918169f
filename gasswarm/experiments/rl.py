"""The paper's RL experiments (Sect. 4.2): Fig. 6 formation, Fig. 7 noise, Fig. 8-9 obstacles,
Fig. 10-11 swarms. Each trains with `controllers/reinforce.py` at the given budget, plots the
windowed episodic reward, and evaluates the result on held-out maps."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from gasswarm.controllers.reinforce import TrainArgs, train
from gasswarm.sim.gas_world import WorldConfig
from gasswarm.experiments.evaluate import evaluate, plot_trajectories

WINDOW = 200


def _windowed(path: Path) -> np.ndarray:
    with open(path) as f:
        r = np.array([float(row["episodic_reward"]) for row in csv.DictReader(f)])
    if len(r) < WINDOW:
        return np.cumsum(r) / np.arange(1, len(r) + 1)
    c = np.cumsum(np.insert(r, 0, 0.0))
    return (c[WINDOW:] - c[:-WINDOW]) / WINDOW


def _curves_plot(curves: dict[str, np.ndarray], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for label, y in curves.items():
        ax.plot(np.arange(len(y)) + min(WINDOW, len(y)), y, label=label, lw=1.4)
    ax.set_xlabel("episode")
    ax.set_ylabel(f"episodic reward ({WINDOW}-episode window)")
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _variants(name: str) -> list[tuple[str, WorldConfig, WorldConfig]]:
    """(label, training world, evaluation world) per curve."""
    if name == "rl-formation":
        return [(f, WorldConfig(formation=f), WorldConfig(formation=f)) for f in ("uniform", "random")]
    if name == "rl-noise":
        return [(f"mu_noise {m:.1f}", WorldConfig(mu_noise=m), WorldConfig(mu_noise=m)) for m in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)]
    if name == "rl-obstacles":
        return [(f"{k} obstacles", WorldConfig(n_obstacles=k), WorldConfig(n_obstacles=k)) for k in (0, 20)]
    if name == "rl-swarm":
        return [("20 robots (Fig. 10)", WorldConfig(n_obstacles=20), WorldConfig(n_robots=20, n_obstacles=20)),
                ("30 robots, 20 obstacles, random sensors, mu 0.4 (Fig. 11)",
                 WorldConfig(n_obstacles=20, formation="random", mu_noise=0.4),
                 WorldConfig(n_robots=30, n_obstacles=20, formation="random", mu_noise=0.4))]
    raise ValueError(f"unknown experiment {name!r}: rl-formation, rl-noise, rl-obstacles or rl-swarm")


def run(name: str, episodes: int = 10_000, eval_episodes: int = 1000, seed: int = 1, out: Path | None = None,
        progress: bool = False, log=print) -> dict:
    out = out or Path("runs") / f"experiment-{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    curves, rows = {}, []
    for label, train_world, eval_world in _variants(name):
        log(f"{name}: training '{label}' for {episodes} episodes")
        summary = train(TrainArgs(seed=seed, total_episodes=episodes, world=train_world, out_dir=str(out / "runs")),
                        progress=progress, log=log)
        curves[label] = _windowed(Path(summary["run_dir"]) / "episodic_rewards.csv")
        ev = evaluate(f"policy:{summary['policy']}", eval_world,
                      episodes=eval_episodes if eval_world.n_robots == 1 else max(eval_episodes // 10, 1),
                      seed=seed, keep_trajectories=3)
        plot_trajectories(ev, out / f"trajectories_{len(rows)}.png", f"{name}: {label}")
        rows.append({"variant": label, "train_seconds": summary["seconds"],
                     "final_windowed_reward": round(float(curves[label][-1]), 3), **ev.public()})
        log(f"  {label}: success {ev.success_rate:.3f}, collisions/episode {ev.collisions_per_episode:.2f}")
    _curves_plot(curves, out / "episodic_reward.png", f"{name}: windowed episodic reward")
    (out / "results.json").write_text(json.dumps(rows, indent=2))
    md = ["| variant | train s | final windowed reward | success | collisions / episode | episodes w/o robot collision "
          "| steps to source | path efficiency |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['variant']} | {r['train_seconds']} | {r['final_windowed_reward']} | {r['success_rate']:.3f} | "
                  f"{r['collisions_per_episode']:.2f} | {r['episodes_without_robot_collision']:.3f} | "
                  f"{r['steps_to_source']:.1f} | {r['path_efficiency']:.3f} |")
    (out / "results.md").write_text("\n".join(md) + "\n")
    return {"experiment": name, "out": str(out), "rows": rows, "plot": str(out / "episodic_reward.png")}


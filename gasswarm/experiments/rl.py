"""The paper's RL experiments (Sect. 4.2) and ours beyond them, one command each
(`gasswarm experiment rl-*`):

- rl-formation (Fig. 6): uniform sensors, one random formation per training run, new random
  angles every episode: the two readings of the paper's "random formation".
- rl-noise (Fig. 7), rl-obstacles (Fig. 8-9), rl-swarm (Fig. 10-11).
- rl-ppo: PPO beside REINFORCE, the same worlds and budget.
- rl-safety: what the safety shield and a richer observation each contribute, on the targets'
  settings (20 obstacles; 30 robots, 20 obstacles, mu_noise 0.4).

Each variant trains (controllers/training.py) for every seed, its windowed episodic reward is
plotted against episode with the variants on one axis, a table says what converges, by when
and to what, and every seed's policy is evaluated on the same held-out maps.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gasswarm.config import load_model
from gasswarm.experiments.evaluate import plot_trajectories
from gasswarm.experiments.executors import Executor, Task
from gasswarm.experiments.executors.local import InProcessExecutor
from gasswarm.experiments.training_tasks import evaluate_task, train_task, unpack_run
from gasswarm.rl.train import TrainArgs
from gasswarm.rl.world import WorldConfig

WINDOW = 200  # episodes in the moving average of the reward curves
TAIL = 1000  # episodes the final level is averaged over
CONFIGS = Path(__file__).resolve().parents[1] / "configs"
OBSTACLES = WorldConfig(n_obstacles=20)
CROWD = WorldConfig(n_robots=30, n_obstacles=20, mu_noise=0.4)
NAMES = ("rl-formation", "rl-noise", "rl-obstacles", "rl-swarm", "rl-ppo", "rl-safety")


@dataclass
class Variant:
    label: str
    args: dict  # TrainArgs fields; total_episodes and seed come from the run
    evals: list[tuple[str, WorldConfig]]  # held-out settings (the world's shield as given)
    # also evaluate with the shield switched the other way (what the shield adds or takes)
    shield_both_ways: bool = False
    plot: str | None = None  # trajectories of this held-out setting (Fig. 9-11)


@dataclass
class Experiment:
    title: str
    variants: list[Variant]
    seeds: tuple[int, ...] = (1,)
    notes: list[str] = field(default_factory=list)


def random_formation_deg(seed: int, count: int = 6) -> tuple[float, ...]:
    """One random formation for a whole training run (the per-run reading of Sect. 4.2.2)."""
    return tuple(float(round(a, 2)) for a in np.sort(np.random.default_rng(seed).uniform(0.0, 360.0, count)))


def experiment(name: str, seeds: tuple[int, ...] | None = None) -> Experiment:
    if name == "rl-formation":
        seeds = seeds or (1, 2, 3)
        return Experiment("Fig. 6: sensor formation", [
            Variant("uniform", {"world": WorldConfig()}, [("open map", WorldConfig())]),
            Variant("random, one formation per run", {"world": "per-run"}, [("open map", "per-run")]),
            Variant("random, new angles every episode", {"world": WorldConfig(formation="random")},
                    [("open map", WorldConfig(formation="random"))])], seeds,
            ["per run: the angles are drawn from the run's seed (random_formation_deg) and kept for every "
             "episode and for the evaluation"])
    if name == "rl-noise":
        return Experiment("Fig. 7: sensor noise", [
            Variant(f"mu_noise {m:.1f}", {"world": WorldConfig(mu_noise=m)}, [("same noise", WorldConfig(mu_noise=m))])
            for m in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)], seeds or (1,))
    if name == "rl-obstacles":
        return Experiment("Fig. 8-9: obstacles", [
            Variant(f"{k} obstacles", {"world": WorldConfig(n_obstacles=k)}, [(f"{k} obstacles", WorldConfig(n_obstacles=k))],
                    plot=f"{k} obstacles") for k in (0, 20)], seeds or (1,))
    if name == "rl-swarm":
        fig11 = dict(n_obstacles=20, mu_noise=0.4)
        return Experiment("Fig. 10-11: swarms sharing one policy", [
            Variant("20 obstacles (Fig. 10)", {"world": WorldConfig(n_obstacles=20)},
                    [("20 robots, 20 obstacles", WorldConfig(n_robots=20, n_obstacles=20))], plot="20 robots, 20 obstacles"),
            Variant("Fig. 11, random per episode", {"world": WorldConfig(formation="random", **fig11)},
                    [("30 robots, 20 obstacles, mu 0.4, random per episode",
                      WorldConfig(n_robots=30, formation="random", **fig11))]),
            Variant("Fig. 11, random per run", {"world": ("per-run", fig11)},
                    [("30 robots, 20 obstacles, mu 0.4, this run's formation", ("per-run", dict(n_robots=30, **fig11)))],
                    plot="30 robots, 20 obstacles, mu 0.4, this run's formation")], seeds or (1,))
    if name == "rl-ppo":
        return Experiment("PPO beside REINFORCE", [
            Variant(f"{alg}, {label}", {"algorithm": alg, "world": world}, [(label, world)])
            for label, world in (("open map", WorldConfig()), ("20 obstacles", OBSTACLES)) for alg in ("reinforce", "ppo")],
            seeds or (1, 2, 3), ["the paper's 7 x 16 x 16 x 36 network, 64 episodes per update and learning rate "
                                 "3e-3 for both; PPO's own settings are TrainArgs.ppo's defaults"])
    if name == "rl-safety":
        shielded = load_model(CONFIGS / "train_shielded.yaml", TrainArgs)
        rich = load_model(CONFIGS / "train_rich.yaml", TrainArgs)
        settings = [("20 obstacles", OBSTACLES), ("30 robots, 20 obstacles, mu 0.4", CROWD)]

        def fields(args: TrainArgs, shield: bool) -> dict:
            flip = {"shield": shield}
            return {"algorithm": args.algorithm, "hidden": args.hidden, "learning_rate": args.learning_rate,
                    "batch_episodes": args.batch_episodes, "entropy_coef": args.entropy_coef,
                    "world": dataclasses.replace(args.world, **flip),
                    "extra_worlds": [dataclasses.replace(w, **flip) for w in args.extra_worlds]}

        return Experiment("Safety: the shield and a richer observation, measured apart", [
            Variant("Eq. 5 state, trained without shield", fields(shielded, False), settings, shield_both_ways=True),
            Variant("scan + neighbours, trained without shield", fields(rich, False), settings, shield_both_ways=True),
            Variant("Eq. 5 state, trained with shield (shipped)", fields(shielded, True),
                    [(k, dataclasses.replace(w, shield=True)) for k, w in settings], shield_both_ways=True,
                    plot="30 robots, 20 obstacles, mu 0.4"),
            Variant("scan + neighbours, trained with shield", fields(rich, True),
                    [(k, dataclasses.replace(w, shield=True)) for k, w in settings], shield_both_ways=True)],
            seeds or (11,), ["configs/train_shielded.yaml and train_rich.yaml; the shield switched off or on at "
                             "evaluation as shown"])
    raise ValueError(f"unknown experiment {name!r}: {', '.join(NAMES)}")


def _resolve(world, seed: int) -> WorldConfig:
    """'per-run' (or ('per-run', fields)): this seed's fixed random formation."""
    if isinstance(world, WorldConfig):
        return world
    extra = world[1] if isinstance(world, tuple) else {}
    return WorldConfig(formation="fixed", sensor_angles_deg=random_formation_deg(seed), **extra)


def _rewards(run_dir: Path) -> np.ndarray:
    with open(run_dir / "episodic_rewards.csv") as f:
        return np.array([float(row["episodic_reward"]) for row in csv.DictReader(f)])


def windowed(r: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Moving average over `window` episodes (a running mean before the first full window)."""
    if len(r) < window:
        return np.cumsum(r) / np.arange(1, len(r) + 1)
    c = np.cumsum(np.insert(r, 0, 0.0))
    return (c[window:] - c[:-window]) / window


def convergence(rewards: np.ndarray) -> dict:
    """What the curve converges to and by when: `final` the mean reward of the last TAIL
    episodes; `reached_90_at` the first episode where the windowed reward has made 90 % of its
    rise from the first window to `final`; `last_gain` the mean of the last TAIL episodes minus
    that of the TAIL before them (still rising if clearly > 0)."""
    w = windowed(rewards)
    tail = min(TAIL, len(rewards) // 2) or 1
    final = float(rewards[-tail:].mean())
    before = float(rewards[-2 * tail:-tail].mean()) if len(rewards) >= 2 * tail else float("nan")
    start = float(w[0])
    target = start + 0.9 * (final - start)
    above = np.flatnonzero(w >= target) if final >= start else np.flatnonzero(w <= target)
    reached = int(above[0]) + min(WINDOW, len(rewards)) if above.size else None
    return {"final": round(final, 3), "start": round(start, 3), "reached_90_at": reached,
            "last_gain": round(final - before, 3)}


def _curves_plot(curves: dict[str, list[np.ndarray]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 4.8), dpi=110)
    for label, runs in curves.items():
        n = min(len(y) for y in runs)
        ys = np.stack([y[:n] for y in runs])
        x = np.arange(n) + min(WINDOW, n)
        line, = ax.plot(x, ys.mean(axis=0), lw=1.4, label=label + (f" ({len(runs)} seeds)" if len(runs) > 1 else ""))
        if len(runs) > 1:
            ax.fill_between(x, ys.min(axis=0), ys.max(axis=0), color=line.get_color(), alpha=0.15, lw=0)
    ax.set_xlabel("episode")
    ax.set_ylabel(f"episodic reward ({WINDOW}-episode window)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run(name: str, episodes: int = 10_000, eval_episodes: int = 1000, seeds: tuple[int, ...] | None = None,
        out: Path | None = None, log=print, executor: Executor | None = None, listener=None) -> dict:
    """Every training run one task of `executor`, then every held-out evaluation one task
    (default: here, one after the other); the results do not depend on the executor."""
    executor = executor or InProcessExecutor()
    exp = experiment(name, seeds)
    out = out or Path("runs") / f"experiment-{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    todo = []
    for v in exp.variants:
        for seed in exp.seeds:
            fields = dict(v.args) | {"world": _resolve(v.args["world"], seed)}
            todo.append((v, seed, TrainArgs(seed=seed, total_episodes=episodes, out_dir=str(out / "runs"), **fields)))
    log(f"{name}: {len(todo)} training runs of {episodes} episodes on {executor.name} ({executor.workers} workers)")
    trained = executor.map([Task(f"train {v.label} (seed {seed})", train_task, (a,)) for v, seed, a in todo], listener)
    summaries = [unpack_run(s, archive, out / "runs") for s, archive in trained]
    curves, conv_rows, evals = {}, [], []
    for (v, seed, args), summary in zip(todo, summaries):
        rewards = _rewards(Path(summary["run_dir"]))
        curves.setdefault(v.label, []).append(windowed(rewards))
        conv_rows.append({"variant": v.label, "seed": seed, "algorithm": args.algorithm,
                          "train_seconds": summary["seconds"], "policy": summary["policy"],
                          "formation": list(args.world.sensor_angles_deg or []) or args.world.formation,
                          **convergence(rewards)})
        log(f"  trained '{v.label}' (seed {seed}) in {summary['seconds']:.0f} s: {conv_rows[-1]}")
        policy = Path(summary["policy"]).read_bytes()
        for setting, world in v.evals:  # every seed's policy, on the same held-out maps
            world = _resolve(world, seed)
            for shield in ((world.shield, not world.shield) if v.shield_both_ways else (world.shield,)):
                plot = v.plot == setting and seed == exp.seeds[0]
                evals.append(({"variant": v.label, "setting": setting, "shield": shield, "seed": seed},
                              f"policy:{summary['policy']}", Task(f"evaluate {v.label} (seed {seed}) / {setting} / shield {shield}", evaluate_task,
                                   (policy, dataclasses.replace(world, shield=shield), eval_episodes, 3 if plot else 0))))
    eval_rows = []
    for (row, spec, task), ev in zip(evals, executor.map([task for _, _, task in evals], listener)):
        if ev.trajectories:
            plot_trajectories(ev, out / f"trajectories_{len(eval_rows)}.png", f"{row['variant']}: {row['setting']}")
        # the policy as it lies in this experiment's directory, not the task's scratch copy
        eval_rows.append(row | ev.public() | {"controller": spec})
        log(f"  {task.label[len('evaluate '):]}: success {ev.success_rate:.3f}, "
            f"episodes with a collision {ev.episodes_with_collision:.3f}")
    _curves_plot(curves, out / "episodic_reward.png", f"{name}: {exp.title}")
    result = {"experiment": name, "title": exp.title, "episodes": episodes, "seeds": list(exp.seeds),
              "notes": exp.notes, "convergence": conv_rows, "evaluation": eval_rows, "out": str(out),
              "plot": str(out / "episodic_reward.png")}
    (out / "results.json").write_text(json.dumps(result, indent=2))
    (out / "results.md").write_text(markdown(result))
    return result


def markdown(result: dict) -> str:
    lines = [f"# {result['experiment']}: {result['title']} ({result['episodes']} episodes per run, seeds "
             f"{', '.join(map(str, result['seeds']))})", ""] + [f"- {n}" for n in result["notes"]]
    lines += ["", "| variant | seed | final reward (last 1000) | from | 90 % of the rise by episode | "
              "gain over the 1000 before | train s |", "|---|---|---|---|---|---|---|"]
    for r in result["convergence"]:
        lines.append(f"| {r['variant']} | {r['seed']} | {r['final']} | {r['start']} | {r['reached_90_at']} | "
                     f"{r['last_gain']:+} | {r['train_seconds']} |")
    lines += ["", "| variant | held-out setting | shield | seed | episodes | robots reaching | episodes with a collision "
              "| episodes w/o robot collision | steps to source | path efficiency |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["evaluation"]:
        lines.append(f"| {r['variant']} | {r['setting']} | {'on' if r['shield'] else 'off'} | {r['seed']} | {r['episodes']} | "
                     f"{100 * r['success_rate']:.1f} % | {100 * r['episodes_with_collision']:.1f} % | "
                     f"{100 * r['episodes_without_robot_collision']:.1f} % | {r['steps_to_source']:.1f} | "
                     f"{r['path_efficiency']:.3f} |")
    return "\n".join(lines) + "\n"

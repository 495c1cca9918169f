"""What every training run shares, whatever the algorithm: its arguments (the YAML of
`gasswarm train`, one validated model), and its bookkeeping in CleanRL's manner: a run directory
named by algorithm, seed and time holding config.json, checkpoints, a CSV of episodic rewards,
TensorBoard scalars, the exported policy.npz and summary.json, with a rich progress bar."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gasswarm.rl.policy_net import export, world_record
from gasswarm.rl.world import GasWorld, WorldConfig


class PPOArgs(BaseModel):
    """PPO's own settings (Schulman et al. 2017; CleanRL's defaults where they fit)."""

    model_config = ConfigDict(extra="forbid")
    clip: float = Field(0.2, gt=0)
    epochs: int = Field(4, ge=1)
    minibatches: int = Field(4, ge=1)
    gae_lambda: float = Field(0.95, ge=0, le=1)
    value_coef: float = Field(0.5, ge=0)
    max_grad_norm: float = Field(0.5, gt=0)


class TrainArgs(BaseModel):
    """Everything a training run depends on (the YAML of `gasswarm train`)."""

    model_config = ConfigDict(extra="forbid")
    algorithm: Literal["reinforce", "ppo"] = "reinforce"
    seed: int = 1
    total_episodes: int = Field(10_000, ge=1)
    batch_episodes: int = Field(64, ge=1)
    learning_rate: float = Field(3e-3, gt=0)
    gamma: float = Field(0.99, gt=0, le=1)
    baseline: bool = True  # REINFORCE: the batch's mean return per step taken off
    entropy_coef: float = Field(0.01, ge=0)
    hidden: list[int] = Field(default_factory=lambda: [16, 16])
    world: WorldConfig = WorldConfig()
    # a mix of worlds: each batch draws one of these (with `world` as the first), to train one
    # policy for several settings (e.g. with and without obstacles)
    extra_worlds: list[WorldConfig] = Field(default_factory=list)
    ppo: PPOArgs = PPOArgs()
    checkpoint_every: int = Field(50, ge=1)  # updates
    out_dir: str = "runs"
    # 1: two threads took 70 s for what one does in 9 s with another process busy on both cores
    torch_threads: int = Field(1, ge=1)

    def worlds(self) -> list[WorldConfig]:
        worlds = [self.world, *self.extra_worlds]
        keys = [(w.obs_dim, w.n_actions, w.frame_radius_m, w.observation(), w.shield) for w in worlds]
        if any(k != keys[0] for k in keys[1:]):
            raise ValueError("extra_worlds must keep n_sensors, frame_radius_m, n_actions, the formation, the "
                             "observation (ranging_beams, neighbours) and shield of `world`")
        return worlds


def seeded(args: TrainArgs, torch) -> np.random.Generator:
    """Seed torch and return the run's numpy generator (maps, batches)."""
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.torch_threads)
    return np.random.default_rng(args.seed)


def world_batches(run: "TrainingRun", rng: np.random.Generator):
    """(world index, GasWorld of the next batch's episodes) until the budget is spent; with
    extra_worlds, each batch draws its world."""
    worlds = run.worlds
    while run.episodes < run.args.total_episodes:
        k = int(rng.integers(len(worlds))) if len(worlds) > 1 else 0
        yield k, GasWorld(worlds[k], min(run.args.batch_episodes, run.args.total_episodes - run.episodes), rng)


class TrainingRun:
    """The run directory and its logs; `record` after every update, `finish` at the end."""

    def __init__(self, args: TrainArgs, progress: bool, report=None) -> None:
        self.args = args
        self.report = report  # report(episodes, reward over the last 500 episodes), after every update
        self.worlds = args.worlds()  # checked before anything is written
        self.name, self.dir = new_run_dir(Path(args.out_dir), f"{args.algorithm}__{args.seed}__{time.strftime('%Y%m%d-%H%M%S')}")
        (self.dir / "checkpoints").mkdir()
        (self.dir / "config.json").write_text(args.model_dump_json(indent=2))
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(str(self.dir))
        self.writer.add_text("config", f"```\n{args.model_dump_json(indent=2)}\n```")
        self._csv_file = open(self.dir / "episodic_rewards.csv", "w", newline="")
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(["episode", "world", "episodic_reward", "success_rate", "collisions"])
        self.episodes, self.updates = 0, 0
        self.window: list[float] = []
        self.t0 = time.perf_counter()
        self._bar = _progress(progress, args.total_episodes, args.algorithm.upper())

    def record(self, world_index: int, stats: dict, net) -> None:
        """Log one update: stats has per-episode episodic_reward, success and collisions, and
        scalar losses (any other keys)."""
        for r, s, c in zip(stats["episodic_reward"], stats["success"], stats["collisions"]):
            self.episodes += 1
            self._csv.writerow([self.episodes, world_index, f"{r:.4f}", f"{s:.3f}", int(c)])
            self.window.append(float(r))
        self.window = self.window[-500:]
        self.updates += 1
        rate = self.episodes / (time.perf_counter() - self.t0)
        scalars = {"charts/episodic_reward": float(np.mean(stats["episodic_reward"])),
                   "charts/success_rate": float(np.mean(stats["success"])),
                   "charts/collisions_per_episode": float(np.mean(stats["collisions"])),
                   "charts/episodes_per_s": rate}
        scalars.update({f"losses/{k}": v for k, v in stats.items()
                        if k not in ("episodic_reward", "success", "collisions")})
        for tag, value in scalars.items():
            self.writer.add_scalar(tag, value, self.episodes)
        if self._bar is not None:
            self._bar[0].update(self._bar[1], completed=self.episodes, description=(
                f"{self.args.algorithm.upper():9} {rate:6.0f} ep/s  reward(500) {np.mean(self.window):6.2f}"))
        if self.report is not None:
            self.report(self.episodes, float(np.mean(self.window)))
        if self.updates % self.args.checkpoint_every == 0:
            import torch

            torch.save(net.state_dict(), self.dir / "checkpoints" / f"update_{self.updates:05d}.pt")

    def close(self) -> None:
        if self._bar is not None:
            self._bar[0].stop()
            self._bar = None
        self._csv_file.close()
        self.writer.close()

    def finish(self, net, world: WorldConfig) -> dict:
        import torch

        elapsed = time.perf_counter() - self.t0
        torch.save(net.state_dict(), self.dir / "checkpoints" / "final.pt")
        policy = export(net, world, {"trained": {"algorithm": self.args.algorithm, "seed": self.args.seed,
                                                 "episodes": self.episodes, "seconds": round(elapsed, 1),
                                                 "run": self.name, "world": world_record(world)}})
        policy_path = self.dir / "policy.npz"
        policy.save(policy_path)
        summary = {"run_dir": str(self.dir), "policy": str(policy_path), "episodes": self.episodes,
                   "updates": self.updates, "seconds": round(elapsed, 2),
                   "episodes_per_s": round(self.episodes / elapsed, 1),
                   "final_windowed_reward": round(float(np.mean(self.window)), 4) if self.window else None}
        (self.dir / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary


def new_run_dir(parent: Path, name: str) -> tuple[str, Path]:
    """A directory of its own: runs started in the same second with the same seed (parallel
    jobs of an experiment) get -2, -3, ... (mkdir is atomic, so two processes never share one)."""
    parent.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        candidate = name if k == 1 else f"{name}-{k}"
        try:
            (parent / candidate).mkdir()
            return candidate, parent / candidate
        except FileExistsError:
            continue
    raise RuntimeError(f"no free run directory for {name} in {parent}")


def policy_from_checkpoint(run_dir: str | Path, checkpoint: str | Path):
    """Export a saved checkpoint of a run (e.g. to look at the policy part-way through training)."""
    import torch

    from gasswarm.rl.policy_net import make_network

    args = TrainArgs.model_validate_json((Path(run_dir) / "config.json").read_text())
    net = make_network(args.hidden, args.world)
    net.load_state_dict(torch.load(str(checkpoint), map_location="cpu"))  # the policy's (actor's) weights
    return export(net, args.world, {"checkpoint": str(checkpoint)})


def _progress(enabled: bool, total: int, label: str):
    if not enabled:
        return None
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    task = bar.add_task(label, total=total)
    bar.start()
    return bar, task

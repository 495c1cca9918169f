"""REINFORCE for the paper's RL system (Sect. 3.2.1, Alg. 1), in torch, CleanRL style: one
readable file, its arguments one model, every RNG seeded, a run directory named by algorithm,
seed and time holding the config, checkpoints, a CSV of episodic rewards and TensorBoard scalars.

Episodes run in batches through the batched GasWorld (many maps at once); after each batch the
policy is updated with the policy gradient of the discounted returns G_t, with an optional
baseline (the batch's mean return at each step) and an entropy bonus.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gasswarm.controllers.policy import NumpyPolicy
from gasswarm.sim.gas_world import GasWorld, WorldConfig


class TrainArgs(BaseModel):
    """Everything a training run depends on (the YAML of `gasswarm train`)."""

    model_config = ConfigDict(extra="forbid")
    seed: int = 1
    total_episodes: int = Field(10_000, ge=1)
    batch_episodes: int = Field(64, ge=1)
    learning_rate: float = Field(3e-3, gt=0)
    gamma: float = Field(0.99, gt=0, le=1)
    baseline: bool = True
    entropy_coef: float = Field(0.01, ge=0)
    hidden: list[int] = Field(default_factory=lambda: [16, 16])
    world: WorldConfig = WorldConfig()
    # a mix of worlds: each batch draws one of these (with `world` as the first), to train one
    # policy for several settings (e.g. with and without obstacles)
    extra_worlds: list[WorldConfig] = Field(default_factory=list)
    checkpoint_every: int = Field(50, ge=1)  # updates
    out_dir: str = "runs"
    # 1: two threads took 70 s for what one does in 9 s with another process busy on both cores
    torch_threads: int = Field(1, ge=1)


def obs_scale(world: WorldConfig) -> list[float]:
    """Inputs brought to about [-1, 1]: distance differences by the frame diameter, d_min by the
    ranging range, theta_min by pi."""
    return [1.0 / (2 * world.frame_radius_m)] * (world.n_sensors - 1) + [1.0 / world.ranging_max_m, 1.0 / np.pi]


def make_network(args: TrainArgs, world: WorldConfig):
    import torch.nn as nn

    sizes = [world.obs_dim, *args.hidden, world.n_actions]
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.Tanh())
    return nn.Sequential(*layers)


def export(net, world: WorldConfig, meta: dict) -> NumpyPolicy:
    import torch.nn as nn

    linears = [m for m in net if isinstance(m, nn.Linear)]
    weights = [(m.weight.detach().cpu().numpy().T.astype(np.float64), m.bias.detach().cpu().numpy().astype(np.float64))
               for m in linears]
    full = {"obs_scale": obs_scale(world), "n_actions": world.n_actions, "n_sensors": world.n_sensors,
            "frame_radius_m": world.frame_radius_m, "ranging_max_m": world.ranging_max_m, **meta}
    return NumpyPolicy(weights, full)


def policy_from_checkpoint(run_dir: str | Path, checkpoint: str | Path) -> NumpyPolicy:
    """Export a saved checkpoint of a run (e.g. to look at the policy part-way through training)."""
    import torch

    args = TrainArgs.model_validate_json((Path(run_dir) / "config.json").read_text())
    world = args.world
    net = make_network(args, world)
    net.load_state_dict(torch.load(str(checkpoint), map_location="cpu"))
    return export(net, world, {"checkpoint": str(checkpoint)})


def train(args: TrainArgs, progress: bool = True, log=print) -> dict:
    import torch
    from torch.utils.tensorboard import SummaryWriter

    torch.manual_seed(args.seed)
    torch.set_num_threads(args.torch_threads)
    rng = np.random.default_rng(args.seed)
    worlds = [args.world] + list(args.extra_worlds)
    base = worlds[0]
    for w in worlds[1:]:
        if (w.obs_dim, w.n_actions, w.frame_radius_m) != (base.obs_dim, base.n_actions, base.frame_radius_m):
            raise ValueError("extra_worlds must keep n_sensors, frame_radius_m and n_actions of `world`")
    net = make_network(args, base)
    opt = torch.optim.Adam(net.parameters(), lr=args.learning_rate)
    run_name = f"reinforce__{args.seed}__{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir = Path(args.out_dir) / run_name
    (run_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(args.model_dump_json(indent=2))
    writer = SummaryWriter(str(run_dir))
    writer.add_text("config", f"```\n{args.model_dump_json(indent=2)}\n```")
    csv_file = open(run_dir / "episodic_rewards.csv", "w", newline="")
    rewards_csv = csv.writer(csv_file)
    rewards_csv.writerow(["episode", "world", "episodic_reward", "success_rate", "collisions"])
    episodes, update = 0, 0
    window: list[float] = []
    t0 = time.perf_counter()
    bar = _progress(progress, args.total_episodes)
    try:
        while episodes < args.total_episodes:
            k = int(rng.integers(len(worlds))) if len(worlds) > 1 else 0
            n = min(args.batch_episodes, args.total_episodes - episodes)
            stats = _update(net, opt, GasWorld(worlds[k], n, rng), args, torch)
            for r, s, c in zip(stats["episodic_reward"], stats["success"], stats["collisions"]):
                episodes += 1
                rewards_csv.writerow([episodes, k, f"{r:.4f}", f"{s:.3f}", int(c)])
                window.append(float(r))
            window = window[-500:]
            update += 1
            rate = episodes / (time.perf_counter() - t0)
            for tag, value in (("charts/episodic_reward", float(np.mean(stats["episodic_reward"]))),
                               ("charts/success_rate", float(np.mean(stats["success"]))),
                               ("charts/collisions_per_episode", float(np.mean(stats["collisions"]))),
                               ("charts/episodes_per_s", rate), ("losses/policy_loss", stats["loss"]),
                               ("losses/entropy", stats["entropy"])):
                writer.add_scalar(tag, value, episodes)
            if bar is not None:
                bar[0].update(bar[1], completed=episodes,
                              description=f"REINFORCE  {rate:6.0f} ep/s  reward(500) {np.mean(window):6.2f}")
            if update % args.checkpoint_every == 0:
                torch.save(net.state_dict(), run_dir / "checkpoints" / f"update_{update:05d}.pt")
    finally:
        if bar is not None:
            bar[0].stop()
        csv_file.close()
        writer.close()
    elapsed = time.perf_counter() - t0
    torch.save(net.state_dict(), run_dir / "checkpoints" / "final.pt")
    policy = export(net, base, {"trained": {"algorithm": "reinforce", "seed": args.seed, "episodes": episodes,
                                            "seconds": round(elapsed, 1), "run": run_name,
                                            "world": asdict(base) | {"calibration": asdict(base.calibration)}}})
    policy_path = run_dir / "policy.npz"
    policy.save(policy_path)
    summary = {"run_dir": str(run_dir), "policy": str(policy_path), "episodes": episodes, "updates": update,
               "seconds": round(elapsed, 2), "episodes_per_s": round(episodes / elapsed, 1),
               "final_windowed_reward": round(float(np.mean(window)), 4) if window else None}
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def _update(net, opt, world: GasWorld, args: TrainArgs, torch) -> dict:
    obs = world.reset()
    logps, ents, rewards, masks = [], [], [], []
    for _ in range(world.cfg.max_steps):
        active = world.active.copy()
        x = torch.as_tensor(obs * np.asarray(obs_scale(world.cfg)), dtype=torch.float32)
        dist = torch.distributions.Categorical(logits=net(x))
        a = dist.sample()
        obs, r, _, over = world.step(a.numpy())
        logps.append(dist.log_prob(a))
        ents.append(dist.entropy())
        rewards.append(r)
        masks.append(active)
        if over.all():
            break
    rew = np.stack(rewards)  # (T, E, R)
    mask = np.stack(masks).astype(float)
    returns = np.zeros_like(rew)
    g = np.zeros(rew.shape[1:])
    for t in range(len(rew) - 1, -1, -1):
        g = rew[t] + args.gamma * g * mask[t]
        returns[t] = g
    adv = returns
    if args.baseline:
        count = np.maximum(mask.sum(axis=(1, 2), keepdims=True), 1)
        adv = returns - (returns * mask).sum(axis=(1, 2), keepdims=True) / count
    std = np.sqrt(((adv * mask) ** 2).sum() / max(mask.sum(), 1)) + 1e-8
    adv_t = torch.as_tensor(adv / std, dtype=torch.float32)
    mask_t = torch.as_tensor(mask, dtype=torch.float32)
    logp = torch.stack(logps)
    ent = torch.stack(ents)
    n = mask_t.sum().clamp(min=1)
    loss = -(logp * adv_t * mask_t).sum() / n - args.entropy_coef * (ent * mask_t).sum() / n
    opt.zero_grad()
    loss.backward()
    opt.step()
    per_robot = (rew * mask).sum(axis=0)  # (E, R)
    m = world.metrics()
    return {"episodic_reward": per_robot.mean(axis=1), "success": m["success"].mean(axis=1),
            "collisions": m["collisions"].sum(axis=1), "loss": float(loss.item()),
            "entropy": float(((ent * mask_t).sum() / n).item())}


def _progress(enabled: bool, total: int):
    if not enabled:
        return None
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    task = bar.add_task("REINFORCE", total=total)
    bar.start()
    return bar, task

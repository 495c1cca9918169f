"""REINFORCE for the paper's RL system (Sect. 3.2.1, Alg. 1), in torch, CleanRL style: one
readable file for the algorithm, every RNG seeded; the run's arguments and bookkeeping are
controllers/training_run.py's, shared with PPO (controllers/ppo.py).

Episodes run in batches through the batched GasWorld (many maps at once); after each batch the
policy is updated with the policy gradient of the discounted returns G_t, with an optional
baseline (the batch's mean return at each step) and an entropy bonus. With the world's safety
shield on, actions it forbids have probability 0, and a step where it forbids all (the robot
stays) is no choice of the policy's, so it is left out of the gradient.
"""

from __future__ import annotations

import numpy as np

from gasswarm.rl.policy_net import make_network, sample_actions
from gasswarm.rl.run import TrainArgs, TrainingRun, seeded, world_batches
from gasswarm.rl.world import GasWorld


def train(args: TrainArgs, progress: bool = True, log=print, report=None) -> dict:
    import torch

    rng = seeded(args, torch)
    net = make_network(args.hidden, args.world)
    opt = torch.optim.Adam(net.parameters(), lr=args.learning_rate)
    run = TrainingRun(args, progress, report)
    try:
        for k, world in world_batches(run, rng):
            run.record(k, _update(net, opt, world, args, torch), net)
    finally:
        run.close()
    return run.finish(net, args.world)


def _update(net, opt, world: GasWorld, args: TrainArgs, torch) -> dict:
    obs = world.reset()
    logps, ents, rewards, masks = [], [], [], []
    for _ in range(world.cfg.max_steps):
        active = world.active.copy()
        mask = world.action_mask()
        dist, a, actions, chose = sample_actions(net, obs, world.cfg, mask, torch)
        obs, r, _, over = world.step(actions, mask)
        logps.append(dist.log_prob(a))
        ents.append(dist.entropy())
        rewards.append(r)
        masks.append(active & chose)
        if over.all():
            break
    rew = np.stack(rewards)  # (T, E, R)
    mask = np.stack(masks).astype(float)
    returns = np.zeros_like(rew)
    g = np.zeros(rew.shape[1:])
    for t in range(len(rew) - 1, -1, -1):
        g = rew[t] + args.gamma * g  # rewards after a robot is done are 0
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
    return episode_stats(world, rew) | {
        "policy_loss": float(loss.item()), "entropy": float(((ent * mask_t).sum() / n).item())}


def episode_stats(world: GasWorld, rewards: np.ndarray) -> dict:
    """Per episode: the mean over robots of the summed rewards, success rate, collisions."""
    m = world.metrics()
    per_robot = rewards.sum(axis=0)  # (E, R); done robots earn 0
    return {"episodic_reward": per_robot.mean(axis=1), "success": m["success"].mean(axis=1),
            "collisions": m["collisions"].sum(axis=1)}

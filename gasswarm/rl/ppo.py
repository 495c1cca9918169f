"""PPO (Schulman et al. 2017, clipped objective) for the paper's RL system, beside REINFORCE
(controllers/reinforce.py): the same world, the same policy network and budget in episodes, the
same run directory and logs (controllers/training_run.py). CleanRL's ppo.py is the model:
one readable file, every RNG seeded.

Each update collects `batch_episodes` whole episodes through the batched GasWorld, as
REINFORCE does; a separate value network (same hidden sizes, one output) gives generalised
advantage estimates (GAE, lambda 0.95); then `epochs` passes over the robot-steps in
`minibatches` minimise the clipped surrogate, the value error and an entropy bonus, with the
gradient norm clipped. The 100-step limit counts as the episode's end (the state has no clock).
Only the policy network is exported: the value network is for training only.
"""

from __future__ import annotations

import numpy as np

from gasswarm.rl.policy_net import allowed_actions, distribution, make_network, sample_actions, scaled_input
from gasswarm.rl.reinforce import episode_stats
from gasswarm.rl.run import TrainArgs, TrainingRun, seeded, world_batches
from gasswarm.rl.world import GasWorld


def train(args: TrainArgs, progress: bool = True, log=print, report=None) -> dict:
    import torch

    rng = seeded(args, torch)
    policy = make_network(args.hidden, args.world)
    value = make_network(args.hidden, args.world, outputs=1)
    opt = torch.optim.Adam([*policy.parameters(), *value.parameters()], lr=args.learning_rate, eps=1e-5)
    run = TrainingRun(args, progress, report)
    try:
        for k, world in world_batches(run, rng):
            batch, stats = _collect(policy, value, world, args, torch)
            run.record(k, stats | _learn(policy, value, opt, batch, args, torch), policy)
    finally:
        run.close()
    return run.finish(policy, args.world)


def _collect(policy, value, world: GasWorld, args: TrainArgs, torch) -> tuple[dict, dict]:
    """Roll out the batch's episodes; return the acting robot-steps, flattened, with their
    advantages and returns, and the episodes' statistics."""
    obs = world.reset()
    xs, acts, logps, allowed, chose, vals, rews, acting, alive = [], [], [], [], [], [], [], [], []
    with torch.no_grad():
        for _ in range(world.cfg.max_steps):
            active = world.active.copy()
            mask = world.action_mask()
            dist, a, actions, c = sample_actions(policy, obs, world.cfg, mask, torch)
            x = scaled_input(obs, world.cfg, torch)
            xs.append(x)
            acts.append(a)
            logps.append(dist.log_prob(a))
            allowed.append(None if mask is None else allowed_actions(mask, obs.shape[:-1])[1])
            chose.append(c)
            vals.append(value(x)[..., 0].numpy())
            obs, r, _, over = world.step(actions, mask)
            rews.append(r)
            acting.append(active)
            alive.append(world.active.copy())
            if over.all():
                break
    rew, val = np.stack(rews), np.stack(vals)  # (T, E, R)
    alive_next = np.stack(alive).astype(float)
    adv = np.zeros_like(rew)
    gae = np.zeros(rew.shape[1:])
    for t in range(len(rew) - 1, -1, -1):
        next_value = val[t + 1] if t + 1 < len(rew) else np.zeros_like(val[t])
        delta = rew[t] + args.gamma * next_value * alive_next[t] - val[t]
        gae = delta + args.gamma * args.ppo.gae_lambda * alive_next[t] * gae
        adv[t] = gae
    returns = adv + val
    keep = np.stack(acting)
    batch = {"x": torch.stack(xs)[torch.as_tensor(keep)], "a": torch.stack(acts)[torch.as_tensor(keep)],
             "logp": torch.stack(logps)[torch.as_tensor(keep)],
             "adv": torch.as_tensor(adv[keep], dtype=torch.float32),
             "ret": torch.as_tensor(returns[keep], dtype=torch.float32),
             "chose": torch.as_tensor(np.stack(chose)[keep]),
             "allowed": None if allowed[0] is None else torch.as_tensor(np.stack(allowed)[keep])}
    return batch, episode_stats(world, rew)


def _learn(policy, value, opt, batch: dict, args: TrainArgs, torch) -> dict:
    p = args.ppo
    n = len(batch["adv"])
    size = max(n // p.minibatches, 1)
    gen = torch.Generator().manual_seed(args.seed + n)
    clip_fracs, last = [], {}
    for _ in range(p.epochs):
        order = torch.randperm(n, generator=gen)
        for start in range(0, n, size):
            idx = order[start:start + size]
            allowed = None if batch["allowed"] is None else batch["allowed"][idx]
            dist = distribution(policy, batch["x"][idx], allowed, torch)
            logp = dist.log_prob(batch["a"][idx])
            ratio = (logp - batch["logp"][idx]).exp()
            adv = batch["adv"][idx]
            adv = (adv - adv.mean()) / (adv.std() + 1e-8) if len(adv) > 1 else adv
            w = batch["chose"][idx].float()  # a forced stay is no choice of the policy's
            count = w.sum().clamp(min=1)
            surrogate = torch.max(-adv * ratio, -adv * ratio.clamp(1 - p.clip, 1 + p.clip))
            policy_loss = (surrogate * w).sum() / count
            entropy = (dist.entropy() * w).sum() / count
            value_loss = 0.5 * ((value(batch["x"][idx])[..., 0] - batch["ret"][idx]) ** 2).mean()
            loss = policy_loss - args.entropy_coef * entropy + p.value_coef * value_loss
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_([*policy.parameters(), *value.parameters()], p.max_grad_norm)
            opt.step()
            clip_fracs.append(float(((ratio - 1).abs() > p.clip).float().mean()))
            last = {"policy_loss": policy_loss.item(), "value_loss": value_loss.item(), "entropy": entropy.item()}
    return last | {"clip_fraction": float(np.mean(clip_fracs))}

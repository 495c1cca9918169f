"""The policy network shared by the trainers (REINFORCE, PPO): its input scaling, its layers,
its export to the numpy policy the bridge flies, and action sampling under a safety shield's
mask. torch is imported inside the functions, so importing this module needs no torch."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from gasswarm.controllers.policy import NumpyPolicy
from gasswarm.rl.world import WorldConfig


def obs_scale(world: WorldConfig) -> list[float]:
    """Inputs brought to about [-1, 1]: distance differences by the frame diameter, d_min by the
    ranging range, theta_min by pi, the scan's distances and the neighbours' offsets by the
    ranging range."""
    per_range = 1.0 / world.ranging_max_m
    return ([1.0 / (2 * world.frame_radius_m)] * (world.n_sensors - 1) + [per_range, 1.0 / np.pi]
            + [per_range] * (world.ranging_beams + 2 * world.neighbours))


def make_network(hidden: list[int], world: WorldConfig, outputs: int | None = None):
    """obs_dim x hidden... x outputs (default: the world's N_A action logits), tanh between."""
    import torch.nn as nn

    sizes = [world.obs_dim, *hidden, world.n_actions if outputs is None else outputs]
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
            "frame_radius_m": world.frame_radius_m, "ranging_max_m": world.ranging_max_m,
            "observation": world.observation(), "shield": world.shield, **meta}
    return NumpyPolicy(weights, full)


def world_record(world: WorldConfig) -> dict:
    """The world as JSON-ready data, for a policy's meta."""
    return asdict(world) | {"calibration": asdict(world.calibration)}


def scaled_input(obs: np.ndarray, world: WorldConfig, torch):
    return torch.as_tensor(obs * np.asarray(obs_scale(world)), dtype=torch.float32)


def allowed_actions(mask: np.ndarray | None, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray | None]:
    """From a shield's (..., N_A) mask: ((...) True where the policy has a choice, the mask the
    distribution uses: all actions where it has none, so the distribution stays defined)."""
    if mask is None:
        return np.ones(shape, dtype=bool), None
    chose = mask.any(axis=-1)
    return chose, mask | ~chose[..., None]


def distribution(net, x, allowed, torch):
    """The policy's categorical distribution; actions not `allowed` (a bool tensor) get 0."""
    logits = net(x)
    if allowed is not None:
        logits = logits.masked_fill(~allowed, float("-inf"))
    return torch.distributions.Categorical(logits=logits)


def sample_actions(net, obs: np.ndarray, world: WorldConfig, mask: np.ndarray | None, torch):
    """One step's actions for (E, R) robots -> (distribution, sampled (E, R) tensor, the world's
    action indices (N_A where the shield leaves nothing: stay), and (E, R) True where the step
    is a choice the policy made). Masked actions get probability 0."""
    chose, allowed = allowed_actions(mask, obs.shape[:-1])
    dist = distribution(net, scaled_input(obs, world, torch), None if allowed is None else torch.as_tensor(allowed),
                        torch)
    a = dist.sample()
    return dist, a, np.where(chose, a.numpy(), world.n_actions), chose

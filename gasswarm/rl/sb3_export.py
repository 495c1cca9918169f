"""Policies trained with stable-baselines3 on our gym env, exported to the numpy policy the
bridge flies (controllers/policy.py's .npz): `controller: {kind: policy, path: ...}` then flies
them with no torch and no SB3 in the flying environment.

The exchange format is that .npz: an SB3 actor with the default MlpPolicy (a flattened Box
observation, tanh layers, then the action logits) is exactly our network, weights and biases.
Training with sb3-contrib's MaskablePPO takes the shield's mask from the env's action_masks().
"""

from __future__ import annotations

import numpy as np

from gasswarm.controllers.policy import NumpyPolicy
from gasswarm.rl.world import WorldConfig


def export_sb3(model, world: WorldConfig, meta: dict | None = None) -> NumpyPolicy:
    """The SB3 model's actor as a NumpyPolicy for `world` (the env's world it was trained on);
    ValueError for an actor our format cannot hold (another extractor, another activation)."""
    import torch.nn as nn
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = model.policy
    if not isinstance(policy.pi_features_extractor, FlattenExtractor):
        raise ValueError(f"the actor's features extractor is {type(policy.pi_features_extractor).__name__}; "
                         "only the MlpPolicy's FlattenExtractor exports")
    if policy.activation_fn is not nn.Tanh:
        raise ValueError(f"the actor's activation is {policy.activation_fn.__name__}; the numpy policy uses tanh "
                         "(policy_kwargs={'activation_fn': torch.nn.Tanh}, SB3's default for PPO)")
    layers = [m for m in policy.mlp_extractor.policy_net if isinstance(m, nn.Linear)] + [policy.action_net]
    weights = [(m.weight.detach().cpu().numpy().T.astype(np.float64), m.bias.detach().cpu().numpy().astype(np.float64))
               for m in layers]
    if weights[0][0].shape[0] != world.obs_dim or weights[-1][0].shape[1] != world.n_actions:
        raise ValueError(f"the actor maps {weights[0][0].shape[0]} inputs to {weights[-1][0].shape[1]} actions; the "
                         f"world has {world.obs_dim} and {world.n_actions}")
    full = {"obs_scale": [1.0] * world.obs_dim,  # SB3 saw the env's observation as it is
            "n_actions": world.n_actions, "n_sensors": world.n_sensors, "frame_radius_m": world.frame_radius_m,
            "ranging_max_m": world.ranging_max_m, "observation": world.observation(), "shield": world.shield,
            "algorithm": f"{type(model).__module__.split('.')[0]} {type(model).__name__}", **(meta or {})}
    return NumpyPolicy(weights, full)


def train_maskable_ppo(world: WorldConfig, episodes: int, seed: int = 0, hidden: tuple[int, ...] = (64, 64),
                       **ppo_kwargs):
    """sb3-contrib's MaskablePPO on GasSeekEnv(world) for `episodes` episodes (SB3's
    StopTrainingOnMaxEpisodes), SB3's defaults otherwise; returns the model."""
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import StopTrainingOnMaxEpisodes

    from gasswarm.rl.envs import GasSeekEnv

    env = GasSeekEnv(world)
    model = MaskablePPO("MlpPolicy", env, seed=seed, verbose=0, device="cpu",
                        policy_kwargs={"net_arch": list(hidden), "activation_fn": torch.nn.Tanh}, **ppo_kwargs)
    model.learn(total_timesteps=episodes * world.max_steps, callback=StopTrainingOnMaxEpisodes(episodes))
    return model

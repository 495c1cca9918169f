"""The RL world behind the standard APIs: a gymnasium Env (one robot) and a PettingZoo parallel
env (a swarm sharing one policy). Both wrap GasWorld with one map; importing this module
registers `gasswarm/GasSeek-v0` with gymnasium."""

from __future__ import annotations

import functools
from dataclasses import replace

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from gasswarm.rl.world import GasWorld, WorldConfig


def _diff_bound(cfg: WorldConfig) -> float:
    """Distance differences lie within +-2 r (the frame's diameter) plus noise, clipped at 10 sigma."""
    return 2 * cfg.frame_radius_m + 10 * cfg.mu_noise


def _observation_space(cfg: WorldConfig) -> spaces.Box:
    """Eq. 5: N - 1 distance differences (m), d_min (m), theta_min (rad); then the scan's free
    distances (m) and the neighbours' (north, east) offsets (m) when the world has them."""
    b, rng_m = _diff_bound(cfg), cfg.ranging_max_m
    low = [-b] * (cfg.n_sensors - 1) + [0.0, -np.pi] + [0.0] * cfg.ranging_beams + [-rng_m] * (2 * cfg.neighbours)
    high = [b] * (cfg.n_sensors - 1) + [rng_m, np.pi] + [rng_m] * cfg.ranging_beams + [rng_m] * (2 * cfg.neighbours)
    return spaces.Box(np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32)


def _clip(obs: np.ndarray, cfg: WorldConfig) -> np.ndarray:
    space = _observation_space(cfg)
    return np.clip(obs, space.low, space.high).astype(np.float32)


class GasSeekEnv(gym.Env):
    """One robot seeking the source; the paper's single-robot training setting."""

    metadata = {"render_modes": []}

    def __init__(self, config: WorldConfig | None = None, **overrides) -> None:
        cfg = config or WorldConfig()
        self.cfg = replace(cfg, n_robots=1, **overrides)
        self.observation_space = _observation_space(self.cfg)
        self.action_space = spaces.Discrete(self.cfg.n_actions)
        self.world: GasWorld | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.world = GasWorld(self.cfg, 1, self.np_random)
        obs = self.world.reset()
        return _clip(obs[0, 0], self.cfg), {"source_ne_m": self.world.sources[0].copy(), **self._mask_info()}

    def step(self, action):
        obs, reward, _, _ = self.world.step(np.array([[int(action)]]))
        success = bool(self.world.success[0, 0])
        truncated = not success and self.world.t >= self.cfg.max_steps
        info = {"success": success, "collisions": int(self.world.collisions[0, 0]), **self._mask_info()}
        return _clip(obs[0, 0], self.cfg), float(reward[0, 0]), success, truncated, info

    def action_masks(self) -> np.ndarray:
        """The actions the shield allows now (all without the shield), as sb3-contrib's
        MaskablePPO asks for them; an action it forbids is flown as staying put."""
        mask = self.world.action_mask()
        return np.ones(self.cfg.n_actions, dtype=bool) if mask is None else mask[0, 0]

    def _mask_info(self) -> dict:
        return {"action_mask": self.action_masks().astype(np.int8)} if self.cfg.shield else {}


class GasSwarmEnv(ParallelEnv):
    """R robots on one map, each acting on its own observation; one shared policy."""

    metadata = {"render_modes": [], "name": "gasswarm_swarm_v0"}

    def __init__(self, config: WorldConfig | None = None, **overrides) -> None:
        cfg = config or WorldConfig(n_robots=5)
        self.cfg = replace(cfg, **overrides)
        self.possible_agents = [f"robot_{i}" for i in range(self.cfg.n_robots)]
        self.agents: list[str] = []
        self.world: GasWorld | None = None

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return _observation_space(self.cfg)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Discrete(self.cfg.n_actions)

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.world = GasWorld(self.cfg, 1, np.random.default_rng(seed))
        obs = self.world.reset()
        self.agents = list(self.possible_agents)
        return ({a: _clip(obs[0, i], self.cfg) for i, a in enumerate(self.possible_agents)},
                {a: {} for a in self.possible_agents})

    def step(self, actions: dict):
        idx = np.zeros((1, self.cfg.n_robots), dtype=int)
        for a, act in actions.items():
            idx[0, self.possible_agents.index(a)] = int(act)
        obs, reward, done, _ = self.world.step(idx)
        out = ({}, {}, {}, {}, {})
        for a in self.agents:
            i = self.possible_agents.index(a)
            success = bool(self.world.success[0, i])
            out[0][a] = _clip(obs[0, i], self.cfg)
            out[1][a] = float(reward[0, i])
            out[2][a] = success
            out[3][a] = bool(done[0, i]) and not success
            out[4][a] = {"success": success}
        self.agents = [a for a in self.agents if not (out[2][a] or out[3][a])]
        return out


gym.register(id="gasswarm/GasSeek-v0", entry_point="gasswarm.rl.envs:GasSeekEnv")

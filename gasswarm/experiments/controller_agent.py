"""ControllerAgent: any registered controller (ours or a plugin's) acting in the gym and
PettingZoo envs, so a user's controller is scored in the very env a policy is trained on.

Each step it reads the env's world as a controller sees a vehicle (its sensors' values from the
Eq. 2 field, with the world's distance noise; its sensor layout; its position), asks the
controller, and takes the env's discrete action nearest to the commanded heading (a hold: the
action that stays put, index N_A). With the shield, a masked action is replaced by the nearest
allowed one.
"""

from __future__ import annotations

import numpy as np

from gasswarm.config import controller_registry
from gasswarm.core.batch import BatchObservation
from gasswarm.core.sensor_frame import SensorGeometry


class ControllerAgent:
    def __init__(self, env, kind: str, **params) -> None:
        self.env, self.kind, self.params = env, kind, params
        self._ctl = None
        self._world = None

    def _controller(self, world):
        if self._ctl is None or world is not self._world:  # a new episode: a new world, fresh memory
            layout = world.sim.sensors if world.sim.sensors.ndim == 2 else world.sim.sensors[0, 0]
            given = controller_registry.accepted_params(self.kind, {"speed_mps": world.cfg.speed_mps, **self.params})
            self._ctl = controller_registry.build_batch_controller(self.kind, SensorGeometry(layout), **given)
            self._world = world
        return self._ctl

    def actions(self) -> np.ndarray:
        """(R,) the env's action index for each robot of its world (N_A: stay)."""
        world = self.env.world
        cfg = world.cfg
        d = cfg.calibration.distance(world.sim.concentrations())
        if cfg.mu_noise > 0:
            d = d + world.rng.normal(0.0, cfg.mu_noise, size=d.shape)
        values = cfg.calibration.value(d)
        cmd = self._controller(world).decide_batch(
            BatchObservation(values, np.ones(values.shape, bool), world.sim.basis_ned(), world.sim.pos,
                             world.sim.dt_s, d))
        scores = cmd.vel_ne_mps[0] @ world.action_vectors.T  # (R, N_A): alignment with each action
        mask = world.action_mask()
        if mask is not None:
            scores = np.where(mask[0], scores, -np.inf)
        best = np.argmax(scores, axis=-1)
        stay = cmd.hold[0] | ~np.isfinite(scores.max(axis=-1)) | (np.linalg.norm(cmd.vel_ne_mps[0], axis=-1) < 1e-9)
        return np.where(stay, cfg.n_actions, best)

    def act(self) -> int:
        """GasSeekEnv's action (one robot)."""
        return int(self.actions()[0])

    def act_all(self) -> dict:
        """GasSwarmEnv's actions: one per live agent."""
        a = self.actions()
        return {agent: int(a[self.env.possible_agents.index(agent)]) for agent in self.env.agents}

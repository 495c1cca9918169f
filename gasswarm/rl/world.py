"""GasWorld: the paper's RL environment (Sect. 3.2, 4.2.1), batched: E maps x R robots.

A 50 m x 50 m map with the gas source at a random position, robots at random starts, and
optionally circular obstacles placed so that every start stays connected to the source. Each
robot has N sensors on its frame's edge (uniform ring, or random angles per episode). Per step:

- state (Eq. 5): d_i - d_0 for i = 1..N-1, the sensor-to-source distances obtained from the
  sensor values through the Eq. 2 inversion plus N(0, mu_noise) noise, then d_min and
  theta_min from the ranging sensor (obstacles, other robots, the map's edges);
- action (Eq. 3): one of N_A unit vectors (cos 2 pi k / N_A, sin 2 pi k / N_A) as (north, east),
  flown at `speed_mps` for one step;
- reward (Eq. 7): r_success when within epsilon of the source, r_collision when the move is
  cancelled by a collision, otherwise a(t) . u(p_dest - p(t-1)).

A robot that reaches the source is done and, by default, leaves the map (it lands), so it is no
obstacle to the others. An episode ends when every robot is done or after `max_steps`.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import ConfigDict, Field
from pydantic.dataclasses import dataclass

from gasswarm.core.rotation import ring_directions
from gasswarm.core.path_metrics import path_efficiency
from gasswarm.core.calibration import RL_WORLD_BETA_M, Eq2Calibration
from gasswarm.rl.shield import safe_moves
from gasswarm.batchsim.simulator import BatchSimulator
from gasswarm.rl.range_scan import free_distances, nearest_neighbours
from gasswarm.fields.plumes import SqrtDistancePlume
from gasswarm.batchsim.layouts import random_layout
from gasswarm.core.sensor_frame import SensorGeometry


def eq2_fit(beta: float = RL_WORLD_BETA_M) -> Eq2Calibration:
    """The Eq. 2 fit reading 1000 at the source and 100 at 50 m, valid out to beta (the map's
    diagonal is 71 m, beyond the 55 m of the sensor-count study's default)."""
    return Eq2Calibration.spanning(beta)


@dataclass(frozen=True, config=ConfigDict(extra="forbid"))
class WorldConfig:
    """The world of one training or evaluation run (also the `world` of a training YAML:
    validated, so a wrong value is an error naming the field)."""

    map_size_m: float = Field(50.0, gt=0)
    n_robots: int = Field(1, ge=1, le=100)
    n_sensors: int = Field(6, ge=2, le=64)
    frame_radius_m: float = Field(0.5, gt=0)  # sensors sit on the frame's edge; also the collision radius
    # uniform: the paper's ring; random: new random angles for every robot in every episode;
    # fixed: `sensor_angles_deg` on every robot (one random draw per training run, the other
    # reading of the paper's "random formation", Sect. 4.2.2)
    formation: Literal["uniform", "random", "fixed"] = "uniform"
    sensor_angles_deg: tuple[float, ...] | None = None
    mu_noise: float = Field(0.0, ge=0)  # N(0, mu_noise) on every sensor's distance estimate (m)
    n_obstacles: int = Field(0, ge=0, le=100)
    obstacle_radius_m: float = Field(2.0, gt=0)
    speed_mps: float = Field(1.0, gt=0)
    max_steps: int = Field(100, ge=1)
    success_radius_m: float = Field(1.0, gt=0)  # epsilon
    r_success: float = 2.0
    r_collision: float = -2.0
    n_actions: int = Field(36, ge=2)
    ranging_max_m: float = Field(5.0, gt=0)
    min_start_distance_m: float = Field(5.0, ge=0)
    remove_on_success: bool = True
    # the safety shield (rl/shield.py): unsafe actions are masked before sampling, and
    # one chosen anyway is replaced by staying put
    shield: bool = False
    # richer observations than Eq. 5, appended to it: free distances along this many evenly
    # spaced directions (a 2-D lidar), and the offsets of this many nearest robots in range
    ranging_beams: int = Field(0, ge=0, le=72)
    neighbours: int = Field(0, ge=0, le=10)
    calibration: Eq2Calibration = Field(default_factory=eq2_fit)

    def __post_init__(self) -> None:
        fixed = self.formation == "fixed"
        if fixed and (self.sensor_angles_deg is None or len(self.sensor_angles_deg) != self.n_sensors):
            raise ValueError(f"formation 'fixed' needs sensor_angles_deg with n_sensors = {self.n_sensors} angles, "
                             f"got {self.sensor_angles_deg}")
        if not fixed and self.sensor_angles_deg is not None:
            raise ValueError(f"sensor_angles_deg is only for formation 'fixed' (formation is {self.formation!r})")

    def layout(self, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
        """The sensors' body-frame positions: (N, 2) shared, or shape + (N, 2) when random."""
        if self.formation == "uniform":
            return SensorGeometry.ring(self.n_sensors, self.frame_radius_m).positions_body_m
        if self.formation == "fixed":
            return SensorGeometry.at_angles(self.sensor_angles_deg, self.frame_radius_m).positions_body_m
        return random_layout(shape, self.n_sensors, self.frame_radius_m, rng)

    @property
    def obs_dim(self) -> int:
        return self.n_sensors - 1 + 2 + self.ranging_beams + 2 * self.neighbours

    def observation(self) -> dict:
        """What a policy's input depends on beyond Eq. 5 (kept in the policy file)."""
        return {"ranging_beams": self.ranging_beams, "neighbours": self.neighbours,
                "formation": self.formation, "sensor_angles_deg": self.sensor_angles_deg}

    def actions(self) -> np.ndarray:
        return ring_directions(self.n_actions)


class GasWorld:
    def __init__(self, cfg: WorldConfig, n_envs: int, rng: np.random.Generator) -> None:
        self.cfg, self.n_envs, self.rng = cfg, n_envs, rng
        self.action_vectors = cfg.actions()
        self.plume = SqrtDistancePlume((0.0, 0.0), cfg.calibration.alpha, cfg.calibration.beta, cfg.calibration.gamma)
        self.sim: BatchSimulator | None = None

    # ------------------------------------------------------------------ maps
    def _sample_points(self, count: int, margin: float) -> np.ndarray:
        return self.rng.uniform(margin, self.cfg.map_size_m - margin, size=(self.n_envs, count, 2))

    def _starts(self, sources: np.ndarray) -> np.ndarray:
        cfg, E, R = self.cfg, self.n_envs, self.cfg.n_robots
        starts = np.zeros((E, R, 2))
        clearance = 2 * cfg.frame_radius_m + 0.5
        for i in range(R):
            todo = np.ones(E, dtype=bool)
            for _ in range(1000):
                cand = self._sample_points(1, cfg.frame_radius_m + 0.5)[:, 0]
                ok = np.linalg.norm(cand - sources, axis=-1) >= cfg.min_start_distance_m
                if i:
                    ok &= (np.linalg.norm(starts[:, :i] - cand[:, None], axis=-1) >= clearance).all(axis=1)
                starts[todo & ok, i] = cand[todo & ok]
                todo &= ~ok
                if not todo.any():
                    break
            else:
                raise RuntimeError("could not place the robots: the map is too crowded")
        return starts

    def _obstacles(self, sources: np.ndarray, starts: np.ndarray) -> np.ndarray:
        cfg, E, K = self.cfg, self.n_envs, self.cfg.n_obstacles
        if K == 0:
            return np.zeros((E, 0, 3))
        obstacles = np.zeros((E, K, 3))
        todo = np.ones(E, dtype=bool)
        keep_out = cfg.obstacle_radius_m + cfg.frame_radius_m + 1.0
        for _ in range(50):
            centres = self._sample_points(K, 0.0)
            points = np.concatenate([starts, sources[:, None]], axis=1)  # (E, R + 1, 2)
            clear = np.linalg.norm(centres[:, :, None] - points[:, None], axis=-1).min(axis=2) >= keep_out
            radius = np.where(clear, cfg.obstacle_radius_m, 0.0)  # an obstacle on a start or the source is dropped
            cand = np.concatenate([centres, radius[..., None]], axis=-1)
            ok = self._connected(cand, sources, starts)
            obstacles[todo & ok] = cand[todo & ok]
            todo &= ~ok
            if not todo.any():
                break
        # maps that stayed blocked after 50 draws fly without obstacles rather than unsolvable
        return obstacles

    def _connected(self, obstacles: np.ndarray, sources: np.ndarray, starts: np.ndarray, cell: float = 1.0) -> np.ndarray:
        """(E,) True where every start connects to the source through free 1 m cells (flood fill)."""
        cfg = self.cfg
        n = int(np.ceil(cfg.map_size_m / cell))
        centres = (np.arange(n) + 0.5) * cell
        gn, ge = np.meshgrid(centres, centres, indexing="ij")
        d = np.sqrt((gn[None, :, :, None] - obstacles[:, None, None, :, 0]) ** 2
                    + (ge[None, :, :, None] - obstacles[:, None, None, :, 1]) ** 2)
        blocked = ((d < obstacles[:, None, None, :, 2] + cfg.frame_radius_m) & (obstacles[:, None, None, :, 2] > 0)).any(-1)
        free = ~blocked
        idx = lambda p: np.clip((p / cell).astype(int), 0, n - 1)  # noqa: E731
        reach = np.zeros_like(free)
        e = np.arange(self.n_envs)
        si = idx(sources)
        reach[e, si[:, 0], si[:, 1]] = True
        reach &= free
        for _ in range(4 * n):
            grown = reach.copy()
            grown[:, 1:] |= reach[:, :-1]
            grown[:, :-1] |= reach[:, 1:]
            grown[:, :, 1:] |= reach[:, :, :-1]
            grown[:, :, :-1] |= reach[:, :, 1:]
            grown &= free
            if (grown == reach).all():
                break
            reach = grown
        st = idx(starts)
        return reach[e[:, None], st[..., 0], st[..., 1]].all(axis=1)

    # ------------------------------------------------------------------ episodes
    def reset(self) -> np.ndarray:
        cfg = self.cfg
        sources = self._sample_points(1, 2.0)[:, 0]
        starts = self._starts(sources)
        obstacles = self._obstacles(sources, starts)
        layout = cfg.layout((self.n_envs, cfg.n_robots), self.rng)
        s = cfg.map_size_m
        self.sim = BatchSimulator(self.plume, starts, layout, obstacles, robot_radius_m=cfg.frame_radius_m,
                                  map_bounds_m=(0.0, s, 0.0, s), ranging_max_m=cfg.ranging_max_m, rng=self.rng,
                                  source_offsets_ne_m=sources, ranging_walls=True)
        self.sources = sources
        self.t = 0
        shape = (self.n_envs, cfg.n_robots)
        self.success = np.zeros(shape, dtype=bool)
        self.steps_to_source = np.full(shape, -1)
        self.collisions = np.zeros(shape, dtype=int)
        self.robot_collisions = np.zeros(shape, dtype=int)
        self.path_length = np.zeros(shape)
        self.start_distance = self.sim.distance_to_source()
        self.trajectory = [self.sim.pos.copy()]
        return self.observe()

    @property
    def active(self) -> np.ndarray:
        return self.sim.active

    def observe(self) -> np.ndarray:
        """(E, R, obs_dim): Eq. 5 for every robot, then the scan and neighbours if configured."""
        sim, cfg = self.sim, self.cfg
        values = sim.concentrations()
        d = cfg.calibration.distance(values)
        if cfg.mu_noise > 0:
            d = d + self.rng.normal(0.0, cfg.mu_noise, size=d.shape)
        d_min, theta = sim.ranging()
        parts = [d[..., 1:] - d[..., :1], d_min[..., None], theta[..., None]]
        if cfg.ranging_beams:
            parts.append(free_distances(sim, ring_directions(cfg.ranging_beams)))
        if cfg.neighbours:
            parts.append(nearest_neighbours(sim, cfg.neighbours).reshape(*d.shape[:2], -1))
        return np.concatenate(parts, axis=-1)

    def action_mask(self) -> np.ndarray | None:
        """(E, R, N_A) the actions the shield allows (None without the shield); a robot with none
        allowed stays (action index N_A)."""
        if not self.cfg.shield:
            return None
        return safe_moves(self.sim, self.action_vectors * self.cfg.speed_mps * self.sim.dt_s)

    def step(self, actions: np.ndarray, mask: np.ndarray | None = None):
        """actions (E, R) action indices (N_A: stay) -> (obs, reward (E, R), done (E, R),
        episode_over (E,)). With the shield, an action it does not allow is replaced by staying
        (`mask`: this step's action_mask(), if the caller already has it)."""
        actions = np.asarray(actions)
        stay = actions >= self.cfg.n_actions
        headings = self.action_vectors[np.where(stay, 0, actions)]
        if self.cfg.shield:
            mask = self.action_mask() if mask is None else mask
            stay = stay | ~np.take_along_axis(mask, np.minimum(actions, self.cfg.n_actions - 1)[..., None], -1)[..., 0]
        return self.step_vectors(np.where(stay[..., None], 0.0, headings))

    def step_vectors(self, headings: np.ndarray):
        """Like step() for any headings (E, R, 2), scaled to unit length (zero: stay); for
        controllers that are not restricted to the N_A actions."""
        cfg, sim = self.cfg, self.sim
        active = sim.active.copy()
        norm = np.linalg.norm(headings, axis=-1, keepdims=True)
        a = np.where(norm > 1e-12, headings / np.maximum(norm, 1e-12), 0.0)
        to_source = sim.source_ne_m[:, None, :] - sim.pos
        u = to_source / np.maximum(np.linalg.norm(to_source, axis=-1, keepdims=True), 1e-9)
        before = sim.pos.copy()
        res = sim.step(a * cfg.speed_mps)
        self.path_length += np.linalg.norm(sim.pos - before, axis=-1)
        dist = sim.distance_to_source()
        arrived = active & ~res.collided & (dist < cfg.success_radius_m)
        reward = np.where(res.collided, cfg.r_collision, (a * u).sum(axis=-1))
        reward = np.where(arrived, cfg.r_success, reward)
        reward = np.where(active, reward, 0.0)
        self.collisions += res.collided
        self.robot_collisions += res.hit_robot
        self.t += 1
        self.success |= arrived
        self.steps_to_source = np.where(arrived, self.t, self.steps_to_source)
        sim.active = active & ~arrived & (self.t < cfg.max_steps)
        if cfg.remove_on_success:
            sim.present &= ~arrived
        self.trajectory.append(sim.pos.copy())
        done = active & ~sim.active
        return self.observe(), reward, done, ~sim.active.any(axis=1)

    def metrics(self) -> dict:
        """Per-episode results after the episode ended."""
        eff = np.where(self.success, path_efficiency(self.start_distance, self.sim.distance_to_source(),
                                                     self.path_length), 0.0)
        return {"success": self.success, "collisions": self.collisions, "robot_collisions": self.robot_collisions,
                "steps_to_source": self.steps_to_source, "path_efficiency": eff}

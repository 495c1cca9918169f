"""BatchSimulator: many episodes x many robots stepped at once with numpy, no per-robot loop.

Kinematic robots on a 2-D map (north, east in metres), each a circular frame carrying N gas
sensors. A step moves every robot by its commanded velocity x dt; a move that would overlap an
obstacle, another robot or leave the map is cancelled and flagged (the paper's environment,
Sect. 4.2.1). Sensors read the plume at their positions plus N(0, noise_sigma) noise; a ranging
sensor gives each robot the distance to the nearest surface (d_min) and its bearing (theta_min,
Sect. 3.2.3). Arrays are (E, R, ...) for E episodes of R robots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gasswarm.sim.plumes import PlumeModel


@dataclass
class StepResult:
    moved: np.ndarray  # (E, R) bool: the move was carried out
    collided: np.ndarray  # (E, R) bool: the move was cancelled by a collision
    hit_obstacle: np.ndarray  # (E, R) bool
    hit_robot: np.ndarray  # (E, R) bool
    left_map: np.ndarray  # (E, R) bool


class BatchSimulator:
    def __init__(self, plume: PlumeModel, start_ne_m: np.ndarray, sensors_body_m: np.ndarray,
                 obstacles: np.ndarray | None = None, robot_radius_m: float = 0.25, dt_s: float = 1.0,
                 noise_sigma: float = 0.0, map_bounds_m: tuple[float, float, float, float] | None = None,
                 ranging_max_m: float = 5.0, rng: np.random.Generator | None = None,
                 source_offsets_ne_m: np.ndarray | None = None) -> None:
        """start_ne_m: (E, R, 2). sensors_body_m: (N, 2) for all robots or (E, R, N, 2) per robot.
        source_offsets_ne_m: (E, 2) shift of the plume per episode (its source is then at
        plume.source_ne_m + offset), so one plume model serves episodes with different sources.
        obstacles: (E, K, 3) rows of [north, east, radius] (radius 0 = no obstacle), or None.
        map_bounds_m: (north_min, north_max, east_min, east_max), or None for an open plane."""
        self.pos = np.array(start_ne_m, dtype=float)
        if self.pos.ndim != 3 or self.pos.shape[-1] != 2:
            raise ValueError(f"start_ne_m must be (E, R, 2), got {self.pos.shape}")
        self.n_envs, self.n_robots = self.pos.shape[:2]
        self.sensors = np.asarray(sensors_body_m, dtype=float)
        self.plume = plume
        self.obstacles = np.zeros((self.n_envs, 0, 3)) if obstacles is None else np.asarray(obstacles, dtype=float)
        self.robot_radius_m = float(robot_radius_m)
        self.dt_s = float(dt_s)
        self.noise_sigma = float(noise_sigma)
        self.map_bounds_m = map_bounds_m
        self.ranging_max_m = float(ranging_max_m)
        self.rng = rng if rng is not None else np.random.default_rng()
        self.offsets = np.zeros((self.n_envs, 2)) if source_offsets_ne_m is None else \
            np.asarray(source_offsets_ne_m, dtype=float).reshape(self.n_envs, 2)
        self.time_s = 0.0
        self.active = np.ones((self.n_envs, self.n_robots), dtype=bool)  # finished robots stop moving

    # ------------------------------------------------------------------ sensing
    def sensor_positions(self) -> np.ndarray:
        """(E, R, N, 2) sensor positions in the map frame (robots keep yaw 0)."""
        return self.pos[:, :, None, :] + self.sensors

    def basis_ned(self) -> np.ndarray:
        """(E, R, N, 2) basis vectors (centre to sensor) in the map frame."""
        return np.broadcast_to(self.sensors, (self.n_envs, self.n_robots, *self.sensors.shape[-2:]))

    def sense(self) -> np.ndarray:
        """(E, R, N) sensor values with this step's noise."""
        values = self.plume.concentration(self.sensor_positions() - self.offsets[:, None, None, :])
        if self.noise_sigma > 0:
            values = values + self.rng.normal(0.0, self.noise_sigma, size=values.shape)
        return values

    def ranging(self) -> tuple[np.ndarray, np.ndarray]:
        """(d_min, theta_min), each (E, R): distance from the frame's edge to the nearest obstacle
        or robot surface, clipped to ranging_max_m, and its bearing in radians (atan2(east, north));
        theta 0 when nothing is in range."""
        rel_parts, gap_parts = [], []
        if self.obstacles.shape[1]:
            rel_o = self.obstacles[:, None, :, :2] - self.pos[:, :, None, :]  # (E, R, K, 2)
            gap_o = np.linalg.norm(rel_o, axis=-1) - self.obstacles[:, None, :, 2] - self.robot_radius_m
            gap_o = np.where(self.obstacles[:, None, :, 2] > 0, gap_o, np.inf)
            rel_parts.append(rel_o)
            gap_parts.append(gap_o)
        if self.n_robots > 1:
            rel_r = self.pos[:, None, :, :] - self.pos[:, :, None, :]  # (E, R, R, 2): j relative to i
            gap_r = np.linalg.norm(rel_r, axis=-1) - 2 * self.robot_radius_m
            gap_r[:, np.arange(self.n_robots), np.arange(self.n_robots)] = np.inf
            rel_parts.append(rel_r)
            gap_parts.append(gap_r)
        if not gap_parts:
            return np.full(self.pos.shape[:2], self.ranging_max_m), np.zeros(self.pos.shape[:2])
        rel = np.concatenate(rel_parts, axis=2)
        gap = np.concatenate(gap_parts, axis=2)
        nearest = np.argmin(gap, axis=2)
        d_min = np.take_along_axis(gap, nearest[..., None], axis=2)[..., 0]
        vec = np.take_along_axis(rel, nearest[..., None, None], axis=2)[:, :, 0, :]
        in_range = d_min < self.ranging_max_m
        theta = np.where(in_range, np.arctan2(vec[..., 1], vec[..., 0]), 0.0)
        return np.clip(d_min, 0.0, self.ranging_max_m), theta

    # ------------------------------------------------------------------ motion
    def step(self, vel_ne_mps: np.ndarray) -> StepResult:
        """Move every active robot by vel x dt unless that collides; returns what happened."""
        proposed = self.pos + np.where(self.active[..., None], vel_ne_mps * self.dt_s, 0.0)
        r = self.robot_radius_m
        hit_obstacle = np.zeros(self.pos.shape[:2], dtype=bool)
        if self.obstacles.shape[1]:
            d = np.linalg.norm(proposed[:, :, None, :] - self.obstacles[:, None, :, :2], axis=-1)
            hit_obstacle = ((d < self.obstacles[:, None, :, 2] + r) & (self.obstacles[:, None, :, 2] > 0)).any(axis=2)
        hit_robot = np.zeros_like(hit_obstacle)
        if self.n_robots > 1:
            # against the others' proposed and current positions: whichever of them is kept,
            # an accepted move cannot overlap it, so one pass needs no iteration
            eye = np.eye(self.n_robots, dtype=bool)
            for others in (proposed, self.pos):
                d = np.linalg.norm(proposed[:, :, None, :] - others[:, None, :, :], axis=-1)
                hit_robot |= ((d < 2 * r) & ~eye).any(axis=2)
        left_map = np.zeros_like(hit_obstacle)
        if self.map_bounds_m is not None:
            n0, n1, e0, e1 = self.map_bounds_m
            left_map = ((proposed[..., 0] < n0 + r) | (proposed[..., 0] > n1 - r)
                        | (proposed[..., 1] < e0 + r) | (proposed[..., 1] > e1 - r))
        collided = (hit_obstacle | hit_robot | left_map) & self.active
        moved = self.active & ~collided
        self.pos = np.where(moved[..., None], proposed, self.pos)
        self.time_s += self.dt_s
        return StepResult(moved, collided, hit_obstacle & self.active, hit_robot & self.active, left_map & self.active)

    def distance_to_source(self) -> np.ndarray:
        """(E, R) distance from each robot's centre to its episode's source."""
        return self.plume.distance_to_source(self.pos - self.offsets[:, None, :])

    @property
    def source_ne_m(self) -> np.ndarray:
        """(E, 2) each episode's true source."""
        return self.plume.source_ne_m + self.offsets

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
                 source_offsets_ne_m: np.ndarray | None = None, ranging_walls: bool = False) -> None:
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
        self.ranging_walls = ranging_walls  # the map's edges count as surfaces for d_min
        self.rng = rng if rng is not None else np.random.default_rng()
        self.offsets = np.zeros((self.n_envs, 2)) if source_offsets_ne_m is None else \
            np.asarray(source_offsets_ne_m, dtype=float).reshape(self.n_envs, 2)
        self.time_s = 0.0
        self.active = np.ones((self.n_envs, self.n_robots), dtype=bool)  # finished robots stop moving
        # robots no longer on the map (e.g. landed at the source) are not obstacles to the others
        self.present = np.ones((self.n_envs, self.n_robots), dtype=bool)

    # ------------------------------------------------------------------ sensing
    def sensor_positions(self) -> np.ndarray:
        """(E, R, N, 2) sensor positions in the map frame (robots keep yaw 0)."""
        return self.pos[:, :, None, :] + self.sensors

    def basis_ned(self) -> np.ndarray:
        """(E, R, N, 2) basis vectors (centre to sensor) in the map frame."""
        return np.broadcast_to(self.sensors, (self.n_envs, self.n_robots, *self.sensors.shape[-2:]))

    def concentrations(self) -> np.ndarray:
        """(E, R, N) the plume at every sensor, noise-free (each map's source sits at its offset)."""
        return self.plume.concentration(self.sensor_positions() - self.offsets[:, None, None, :])

    def sense(self) -> np.ndarray:
        """(E, R, N) sensor values with this step's noise."""
        values = self.concentrations()
        if self.noise_sigma > 0:
            values = values + self.rng.normal(0.0, self.noise_sigma, size=values.shape)
        return values

    def ranging(self) -> tuple[np.ndarray, np.ndarray]:
        """(d_min, theta_min), each (E, R): distance from the frame's edge to the nearest obstacle
        or robot surface, clipped to ranging_max_m, and its bearing in radians (atan2(east, north));
        theta 0 when nothing is in range."""
        shape = self.pos.shape[:2]
        best = np.full(shape, np.inf)
        vec_n, vec_e = np.zeros(shape), np.zeros(shape)
        pn, pe = self.pos[..., 0], self.pos[..., 1]
        # component arrays and one argmin per kind of neighbour: this is the hot path at scale
        candidates = []
        if self.obstacles.shape[1]:
            on, oe, orad = (self.obstacles[:, None, :, k] for k in range(3))
            dn, de = on - pn[..., None], oe - pe[..., None]
            gap = np.where(orad > 0, np.sqrt(dn * dn + de * de) - orad - self.robot_radius_m, np.inf)
            candidates.append((gap, dn, de))
        if self.n_robots > 1:
            dn, de = pn[:, None, :] - pn[..., None], pe[:, None, :] - pe[..., None]
            gap = np.sqrt(dn * dn + de * de) - 2 * self.robot_radius_m
            gap[:, np.arange(self.n_robots), np.arange(self.n_robots)] = np.inf
            gap = np.where(self.present[:, None, :], gap, np.inf)
            candidates.append((gap, dn, de))
        if self.map_bounds_m is not None and self.ranging_walls:
            n0, n1, e0, e1 = self.map_bounds_m
            r = self.robot_radius_m
            walls = np.stack([pn - n0 - r, n1 - pn - r, pe - e0 - r, e1 - pe - r], axis=-1)  # (E, R, 4)
            wdn = np.stack([n0 - pn, n1 - pn, np.zeros_like(pn), np.zeros_like(pn)], axis=-1)
            wde = np.stack([np.zeros_like(pe), np.zeros_like(pe), e0 - pe, e1 - pe], axis=-1)
            candidates.append((walls, wdn, wde))
        for gap, dn, de in candidates:
            k = np.argmin(gap, axis=2)[..., None]
            g = np.take_along_axis(gap, k, axis=2)[..., 0]
            closer = g < best
            best = np.where(closer, g, best)
            vec_n = np.where(closer, np.take_along_axis(dn, k, axis=2)[..., 0], vec_n)
            vec_e = np.where(closer, np.take_along_axis(de, k, axis=2)[..., 0], vec_e)
        in_range = best < self.ranging_max_m
        theta = np.where(in_range, np.arctan2(vec_e, vec_n), 0.0)
        return np.clip(best, 0.0, self.ranging_max_m), theta

    # ------------------------------------------------------------------ motion
    def step(self, vel_ne_mps: np.ndarray) -> StepResult:
        """Move every active robot by vel x dt unless that collides; returns what happened."""
        proposed = self.pos + np.where(self.active[..., None], vel_ne_mps * self.dt_s, 0.0)
        r = self.robot_radius_m
        qn, qe = proposed[..., 0], proposed[..., 1]
        hit_obstacle = np.zeros(self.pos.shape[:2], dtype=bool)
        if self.obstacles.shape[1]:
            on, oe, orad = (self.obstacles[:, None, :, k] for k in range(3))
            dn, de = qn[..., None] - on, qe[..., None] - oe
            hit_obstacle = ((dn * dn + de * de < (orad + r) ** 2) & (orad > 0)).any(axis=2)
        hit_robot = np.zeros_like(hit_obstacle)
        if self.n_robots > 1:
            # against the others' proposed and current positions: whichever of them is kept,
            # an accepted move cannot overlap it, so one pass needs no iteration
            not_self = ~np.eye(self.n_robots, dtype=bool)
            not_self = not_self & self.present[:, None, :]
            for other in (proposed, self.pos):
                dn, de = qn[..., None] - other[:, None, :, 0], qe[..., None] - other[:, None, :, 1]
                hit_robot |= ((dn * dn + de * de < (2 * r) ** 2) & not_self).any(axis=2)
        left_map = np.zeros_like(hit_obstacle)
        if self.map_bounds_m is not None:
            n0, n1, e0, e1 = self.map_bounds_m
            left_map = (qn < n0 + r) | (qn > n1 - r) | (qe < e0 + r) | (qe > e1 - r)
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

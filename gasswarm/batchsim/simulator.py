"""BatchSimulator: many episodes x many robots stepped at once with numpy, no per-robot loop.

Kinematic robots on a 2-D map (north, east in metres), each a circular frame carrying N gas
sensors. A step moves every robot by its commanded velocity x dt; a move that would overlap an
obstacle, another robot or leave the map is cancelled and flagged (the paper's environment,
Sect. 4.2.1). Sensors read the plume at their positions plus N(0, noise_sigma) noise; a ranging
sensor gives each robot the distance to the nearest surface (d_min) and its bearing (theta_min,
Sect. 3.2.3). Arrays are (E, R, ...) for E episodes of R robots.

With a `response` (core/response.py: an autopilot's dead time, lag and acceleration limits) a
robot's velocity follows its command as that autopilot's would, stepped every RESPONSE_STEP_S
within a tick, and the controller sees that velocity (`vel`): the live law (lead, turn and scale
speed) has something to act on. Without one (the paper's reproduction) a robot moves at its
command at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gasswarm.core.response import RESPONSE_STEP_S, ResponseModel, VelocityResponse
from gasswarm.fields.plumes import PlumeModel

BLOCK_ENVS = 128  # episodes per block of the pairwise checks (see BatchSimulator._blocks)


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
                 source_offsets_ne_m: np.ndarray | None = None, ranging_walls: bool = False,
                 response: ResponseModel | None = None) -> None:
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
        # the obstacles are fixed for the simulator's life: their components and reach, once
        on, oe, orad = (self.obstacles[:, None, :, k] for k in range(3))
        r = self.robot_radius_m
        self._obs_n, self._obs_e = on, oe
        self._obs_reach = np.where(orad > 0, orad + r, -np.inf)  # gap = centre distance - reach
        # one radius for all (the RL world's case): the nearest is the least squared distance,
        # and only that one needs a square root
        radii = np.unique(orad[orad > 0])
        self._obs_one_reach = float(radii[0] + r) if len(radii) == 1 else None
        self._obs_absent = np.where(orad > 0, 0.0, np.inf)
        self._obs_hit2 = np.where(orad > 0, (orad + r) ** 2, -1.0)  # overlap: squared distance below
        self.time_s = 0.0
        self.vel = np.zeros((self.n_envs, self.n_robots, 2))  # each robot's velocity over the ground
        self.response = None if response is None else VelocityResponse(response, (self.n_envs, self.n_robots))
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
        # the offset comes off the (E, R, 2) centres, not the (E, R, N, 2) sensors: one pass fewer
        return self.plume.concentration((self.pos - self.offsets[:, None, :])[:, :, None, :] + self.sensors)

    def sense(self) -> np.ndarray:
        """(E, R, N) sensor values with this step's noise."""
        values = self.concentrations()
        if self.noise_sigma > 0:
            values += self.rng.normal(0.0, self.noise_sigma, size=values.shape)
        return values

    def ranging(self) -> tuple[np.ndarray, np.ndarray]:
        """(d_min, theta_min), each (E, R): distance from the frame's edge to the nearest obstacle
        or robot surface, clipped to ranging_max_m, and its bearing in radians (atan2(east, north));
        theta 0 when nothing is in range."""
        shape = self.pos.shape[:2]
        best, vec_n, vec_e = np.empty(shape), np.empty(shape), np.empty(shape)
        for sl in self._blocks():
            best[sl], vec_n[sl], vec_e[sl] = self._nearest_surface(sl)
        in_range = best < self.ranging_max_m
        theta = np.where(in_range, np.arctan2(vec_e, vec_n), 0.0)
        return np.clip(best, 0.0, self.ranging_max_m), theta

    def _blocks(self):
        """Episode slices of BLOCK_ENVS: the (E, R, K) and (E, R, R) temporaries of a block stay
        in the CPU cache, which made ranging and the collision checks about 1.6x faster at
        10,000 robots than one pass over all episodes (bench/sim_throughput.py)."""
        return [slice(i, i + BLOCK_ENVS) for i in range(0, self.n_envs, BLOCK_ENVS)]

    def _nearest_surface(self, sl: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For the episodes in `sl`: the gap to the nearest surface and the vector to it."""
        pos = self.pos[sl]
        pn, pe = pos[..., 0], pos[..., 1]
        best = np.full(pn.shape, np.inf)
        vec_n, vec_e = np.zeros(pn.shape), np.zeros(pn.shape)
        # per kind of neighbour: (key to minimise, north, east, key -> gap), one argmin each
        candidates = []
        if self.obstacles.shape[1]:
            dn, de = self._obs_n[sl] - pn[..., None], self._obs_e[sl] - pe[..., None]
            d2 = dn * dn
            d2 += de * de
            if self._obs_one_reach is not None:
                d2 += self._obs_absent[sl]
                candidates.append((d2, dn, de, lambda k, reach=self._obs_one_reach: np.sqrt(k) - reach))
            else:
                gap = np.sqrt(d2)
                gap -= self._obs_reach[sl]
                candidates.append((gap, dn, de, None))
        if self.n_robots > 1:
            dn, de = pn[:, None, :] - pn[..., None], pe[:, None, :] - pe[..., None]
            d2 = dn * dn
            d2 += de * de
            d2[:, np.arange(self.n_robots), np.arange(self.n_robots)] = np.inf
            present = self.present[sl]
            if not present.all():
                d2[~np.broadcast_to(present[:, None, :], d2.shape)] = np.inf
            candidates.append((d2, dn, de, lambda k, reach=2 * self.robot_radius_m: np.sqrt(k) - reach))
        if self.map_bounds_m is not None and self.ranging_walls:
            n0, n1, e0, e1 = self.map_bounds_m
            r = self.robot_radius_m
            zero = np.zeros_like(pn)
            candidates.append((np.stack([pn - n0 - r, n1 - pn - r, pe - e0 - r, e1 - pe - r], axis=-1),
                               np.stack([n0 - pn, n1 - pn, zero, zero], axis=-1),
                               np.stack([zero, zero, e0 - pe, e1 - pe], axis=-1), None))
        for key, dn, de, to_gap in candidates:
            k = np.argmin(key, axis=2)[..., None]
            g = np.take_along_axis(key, k, axis=2)[..., 0]
            g = g if to_gap is None else to_gap(g)
            closer = g < best
            best = np.where(closer, g, best)
            vec_n = np.where(closer, np.take_along_axis(dn, k, axis=2)[..., 0], vec_n)
            vec_e = np.where(closer, np.take_along_axis(de, k, axis=2)[..., 0], vec_e)
        return best, vec_n, vec_e

    # ------------------------------------------------------------------ motion
    def displacement(self, vel_ne_mps: np.ndarray) -> np.ndarray:
        """(E, R, 2) how far each active robot moves this tick on its command: vel x dt, or the
        path its response model flies (self.vel is left as the tick's last velocity)."""
        cmd = np.where(self.active[..., None], vel_ne_mps, 0.0)
        if self.response is None:
            self.vel = cmd
            return cmd * self.dt_s
        n = max(int(np.ceil(self.dt_s / RESPONSE_STEP_S - 1e-9)), 1)
        h = self.dt_s / n
        moved = np.zeros_like(cmd)
        for _ in range(n):
            moved = moved + self.response.step(cmd, h) * h
        self.vel = self.response.vel
        return moved

    def step(self, vel_ne_mps: np.ndarray) -> StepResult:
        """Move every active robot on its command unless that collides; returns what happened.
        A robot whose move is cancelled stops."""
        proposed = self.pos + self.displacement(vel_ne_mps)
        shape = self.pos.shape[:2]
        hit_obstacle, hit_robot = np.empty(shape, dtype=bool), np.empty(shape, dtype=bool)
        for sl in self._blocks():
            hit_obstacle[sl], hit_robot[sl] = self._overlaps(proposed[sl], sl)
        r = self.robot_radius_m
        qn, qe = proposed[..., 0], proposed[..., 1]
        left_map = np.zeros_like(hit_obstacle)
        if self.map_bounds_m is not None:
            n0, n1, e0, e1 = self.map_bounds_m
            left_map = (qn < n0 + r) | (qn > n1 - r) | (qe < e0 + r) | (qe > e1 - r)
        collided = (hit_obstacle | hit_robot | left_map) & self.active
        moved = self.active & ~collided
        self.pos = np.where(moved[..., None], proposed, self.pos)
        self._stop(~moved)
        self.time_s += self.dt_s
        return StepResult(moved, collided, hit_obstacle & self.active, hit_robot & self.active, left_map & self.active)

    def _stop(self, where: np.ndarray) -> None:
        self.vel = np.where(where[..., None], 0.0, self.vel)
        if self.response is not None:
            self.response.hold(where)

    def _overlaps(self, proposed: np.ndarray, sl: slice) -> tuple[np.ndarray, np.ndarray]:
        """For the episodes in `sl`: (hit an obstacle, hit a robot) of the proposed positions."""
        qn, qe = proposed[..., 0], proposed[..., 1]
        hit_obstacle = np.zeros(qn.shape, dtype=bool)
        if self.obstacles.shape[1]:
            dn, de = qn[..., None] - self._obs_n[sl], qe[..., None] - self._obs_e[sl]
            dn *= dn
            de *= de
            dn += de
            hit_obstacle = (dn < self._obs_hit2[sl]).any(axis=2)
        hit_robot = np.zeros(qn.shape, dtype=bool)
        if self.n_robots > 1:
            # against the others' proposed and current positions: whichever of them is kept,
            # an accepted move cannot overlap it, so one pass needs no iteration
            not_self = ~np.eye(self.n_robots, dtype=bool) & self.present[sl][:, None, :]
            limit2 = (2 * self.robot_radius_m) ** 2
            for other in (proposed, self.pos[sl]):
                dn, de = qn[..., None] - other[:, None, :, 0], qe[..., None] - other[:, None, :, 1]
                dn *= dn
                de *= de
                dn += de
                hit_robot |= ((dn < limit2) & not_self).any(axis=2)
        return hit_obstacle, hit_robot

    def distance_to_source(self) -> np.ndarray:
        """(E, R) distance from each robot's centre to its episode's source."""
        return self.plume.distance_to_source(self.pos - self.offsets[:, None, :])

    @property
    def source_ne_m(self) -> np.ndarray:
        """(E, 2) each episode's true source."""
        return self.plume.source_ne_m + self.offsets

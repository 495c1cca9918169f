"""TurbulentWorld: E episodes of R robots seeking the source of a puff plume, batched.

The setting of SniffySquad (arXiv 2411.06121) in our simulator: a room of `room_m` (north) x
`length_m` (east, downwind), the wind from the west, the source near the upwind wall and the
robots starting downwind. Each robot carries a ring of sensors (optionally with the MOX
sensor's lag, and noise) and an anemometer. Every `share_period_s` each robot sends its
position and its highest reading to the others (a NAMED_VALUE_FLOAT's worth). With
`obstacles`, two partial walls across the room make a chicane; they reflect the puffs and
stop the robots.

A run succeeds when any robot comes within `success_radius_m` of the source inside
`time_limit_s`; its path efficiency is (shortest way to the source, round the walls, - success
radius) / path flown, of the robot that got there first (SniffySquad's scoring).
"""

from __future__ import annotations

import numpy as np
from pydantic import ConfigDict, Field
from pydantic.dataclasses import dataclass

from gasswarm.core.batch import BatchObservation, SharedReadings
from gasswarm.core.envelope_limits import EnvelopeLimits, separation_caps
from gasswarm.core.path_metrics import ARRIVAL_RADIUS_M, arrival_efficiency
from gasswarm.fields.mox_sensor import (DEFAULT_DECONVOLUTION_WINDOW_S, TGS2620_DECAY_S, TGS2620_RISE_S,
                                        MoxDeconvolver, MoxSensorModel)
from gasswarm.fields.puff_plume import PUFF, PuffPlume
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.fields.walls import crossings, distance_to_walls, shortest_path_m, slide_along_walls
from gasswarm.mavlink.shared_reading import SHARE_PERIOD_S

ROBOT_RADIUS_M = 0.3  # the robots' radius: two touch at twice it; the shortest way keeps it off a wall's ends


@dataclass(frozen=True, config=ConfigDict(extra="forbid"))
class TurbulentSetting:
    name: str = "default"
    wind_speed_mps: float = Field(PUFF.wind_speed_mps, ge=0)
    meander_sigma_mps: float = Field(PUFF.meander_sigma_mps, ge=0)
    meander_tau_s: float = Field(PUFF.meander_tau_s, gt=0)
    emission_rate_gps: float = Field(PUFF.emission_rate_gps, gt=0)
    release_rate_hz: float = Field(PUFF.release_rate_hz, gt=0)
    puff_walk_mps: float = Field(PUFF.puff_walk_mps, ge=0)
    diffusivity_m2ps: float = Field(PUFF.diffusivity_m2ps, ge=0)
    obstacles: bool = False
    # with obstacles: the robots' own avoidance (a range sensor and a wall-following rule, as
    # the bridge's safety layer would act): a command into a wall slides along it, towards its
    # nearer end. False: a blocked move is only cancelled (no controller here knows of walls)
    wall_slide: bool = True
    mox: bool = False
    mox_rise_s: float = Field(TGS2620_RISE_S, gt=0)
    mox_decay_s: float = Field(TGS2620_DECAY_S, gt=0)
    # with mox: each robot inverts its sensors' response on board (MoxDeconvolver, the slope over
    # mox_window_s) before it thresholds or shares a reading
    mox_deconvolve: bool = False
    mox_window_s: float = Field(DEFAULT_DECONVOLUTION_WINDOW_S, gt=0)
    noise_sigma: float = Field(0.5, ge=0)  # mg/m^3 on every reading
    anemometer_sigma_mps: float = Field(0.1, ge=0)
    room_m: float = Field(20.0, gt=0)
    length_m: float = Field(40.0, gt=0)
    n_robots: int = Field(3, ge=1, le=20)
    n_sensors: int = Field(4, ge=3, le=16)
    frame_radius_m: float = Field(0.2, gt=0)
    robot_radius_m: float = Field(ROBOT_RADIUS_M, gt=0)
    # the bridge's separation layer, as it acts live (core/envelope_limits.separation_caps): each
    # robot's speed closing on another limited so that min_separation_m + separation_buffer_m is
    # kept, one too close pushed apart. None: the robots only may not touch (SniffySquad's)
    # (the robots then start that far apart), with the envelope's braking, response time and hard
    # speed bound (safety.braking_decel_mps2, response_time_s, max_speed_mps: the ones live
    # flights take from their configs)
    min_separation_m: float | None = Field(None, gt=0)
    separation_buffer_m: float = Field(1.0, ge=0)
    braking_decel_mps2: float | None = Field(None, gt=0)
    response_time_s: float = Field(0.0, ge=0)
    max_speed_mps: float = Field(2.0, gt=0)
    speed_mps: float = Field(1.0, gt=0)
    dt_s: float = Field(0.25, gt=0)
    time_limit_s: float = Field(120.0, gt=0)
    success_radius_m: float = Field(ARRIVAL_RADIUS_M, gt=0)
    share_period_s: float = Field(SHARE_PERIOD_S, gt=0)
    warm_up_s: float = Field(PUFF.warm_up_s, ge=0)

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        half = self.room_m / 2
        return (-half, half, 0.0, self.length_m)


class TurbulentWorld:
    def __init__(self, setting: TurbulentSetting, n_envs: int, rng: np.random.Generator,
                 end_on_arrival: bool = True) -> None:
        """end_on_arrival: an episode ends when a robot comes within success_radius_m of the source
        (SniffySquad's); False: only when `ended` says so (a robot declared the source, as the
        bridge's vehicles end their seeks), the robots flying on past the source until then."""
        self.s, self.n_envs, self.rng = setting, n_envs, rng
        self.end_on_arrival = end_on_arrival
        self.ended = np.zeros(n_envs, dtype=bool)
        s, E, R = setting, n_envs, setting.n_robots
        n0, n1, e0, e1 = s.bounds_m
        self.sources = np.stack([rng.uniform(n0 + 0.3 * s.room_m, n1 - 0.3 * s.room_m, E),
                                 rng.uniform(e0 + 3.0, e0 + 8.0, E)], axis=-1)
        self.walls = self._walls() if s.obstacles else np.zeros((E, 0, 4))
        self.plume = PuffPlume((0.0, 0.0), 0.0, s.emission_rate_gps, s.release_rate_hz, s.wind_speed_mps, 270.0,
                               s.meander_sigma_mps, s.meander_tau_s, s.puff_walk_mps, PUFF.sigma0_m, s.diffusivity_m2ps,
                               max_age_s=1.5 * s.length_m / max(s.wind_speed_mps, 0.3), substep_s=s.dt_s, rng=rng,
                               meander_region_m=s.bounds_m, walls_m=self.walls, n_plumes=E,
                               source_offsets_ne_m=self.sources)
        self.plume.warm_up(s.warm_up_s)
        self.pos = self._starts()
        self.sensors = SensorGeometry.ring(s.n_sensors, s.frame_radius_m).positions_body_m
        self.mox = MoxSensorModel(s.mox_rise_s, s.mox_decay_s) if s.mox else None
        self.deconvolver = self.setting_deconvolver(s)
        self.t = 0.0
        shape = (E, R)
        # the shortest way to the source: round the walls (kept a robot's radius off their ends),
        # as SniffySquad's path efficiency (shortest path / path flown) has it; on the chicane's
        # maps the straight line is 8 % shorter on the median map, up to 24 %
        self.start_distance = shortest_path_m(self.pos, self.sources, self.walls, s.robot_radius_m, s.bounds_m)
        self.path = np.zeros(shape)
        self.reached = np.zeros(shape, dtype=bool)
        self.reach_time = np.full(shape, np.nan)
        self.reach_path = np.full(shape, np.nan)
        self.collisions = np.zeros(shape, dtype=int)
        self.trajectory = [self.pos.copy()]
        self._shared = SharedReadings(np.zeros((E, R, R - 1, 2)), np.zeros((E, R, R - 1)),
                                      np.zeros((E, R, R - 1), dtype=bool))
        self._next_share_s = 0.0
        self._others = np.array([[j for j in range(R) if j != i] for i in range(R)], dtype=int).reshape(R, R - 1)

    # ------------------------------------------------------------------ the map
    def _walls(self) -> np.ndarray:
        """Two partial walls across the room between the source and the starts: a chicane."""
        s, E = self.s, self.n_envs
        n0, n1, e0, e1 = s.bounds_m
        a_e = self.rng.uniform(e0 + 0.35 * s.length_m, e0 + 0.45 * s.length_m, E)
        b_e = self.rng.uniform(e0 + 0.55 * s.length_m, e0 + 0.65 * s.length_m, E)
        gap = 0.4 * s.room_m  # each wall leaves 40 % of the room open, on alternate sides
        flip = self.rng.random(E) < 0.5
        a_n = np.where(flip, n0, n1 - (s.room_m - gap))
        b_n = np.where(flip, n1 - (s.room_m - gap), n0)
        length = s.room_m - gap
        return np.stack([np.stack([a_n, a_e, a_n + length, a_e], -1), np.stack([b_n, b_e, b_n + length, b_e], -1)], 1)

    def _starts(self) -> np.ndarray:
        s, E, R = self.s, self.n_envs, self.s.n_robots
        n0, n1, e0, e1 = s.bounds_m
        starts = np.zeros((E, R, 2))
        # SniffySquad's 2 m; with the bridge's separation, what it keeps (live, the demo's are 4.5 m+)
        apart = 2.0 if s.min_separation_m is None else max(2.0, s.min_separation_m + s.separation_buffer_m)
        for i in range(R):
            todo = np.ones(E, dtype=bool)
            while todo.any():
                cand = np.stack([self.rng.uniform(n0 + 0.2 * s.room_m, n1 - 0.2 * s.room_m, E),
                                 self.rng.uniform(e0 + 0.7 * s.length_m, e0 + 0.9 * s.length_m, E)], -1)
                ok = (np.linalg.norm(starts[:, :i] - cand[:, None], axis=-1) >= apart).all(axis=1) if i else np.ones(E, bool)
                starts[todo & ok, i] = cand[todo & ok]
                todo &= ~ok
        return starts

    @staticmethod
    def setting_deconvolver(s: TurbulentSetting) -> MoxDeconvolver | None:
        """The inverse the robots run on their MOX readings in this setting, if they do."""
        return MoxDeconvolver(s.mox_rise_s, s.mox_decay_s, s.mox_window_s) if s.mox and s.mox_deconvolve else None

    def distance_to_source(self) -> np.ndarray:
        return np.linalg.norm(self.pos - self.sources[:, None], axis=-1)

    # ------------------------------------------------------------------ sensing
    def observe(self) -> BatchObservation:
        s = self.s
        points = self.pos[:, :, None, :] + self.sensors  # (E, R, N, 2)
        values = self.plume.concentration(points, 0.0)
        if self.mox is not None:
            values = self.mox.update(values, s.dt_s)
        if s.noise_sigma > 0:
            values = values + self.rng.normal(0.0, s.noise_sigma, values.shape)
        if self.deconvolver is not None:  # on board, before anything reads or shares the level
            values = self.deconvolver.update(values, self.t)
        wind = self.plume.wind_at(self.pos)
        if s.anemometer_sigma_mps > 0:
            wind = wind + self.rng.normal(0.0, s.anemometer_sigma_mps, wind.shape)
        shared = None
        if s.n_robots > 1:
            fresh = np.zeros_like(self._shared.fresh)
            pos, value = self._shared.pos_ne_m, self._shared.value
            if self.t + 1e-9 >= self._next_share_s:  # everyone sends at the share rate
                self._next_share_s += s.share_period_s
                level = values.max(axis=-1).astype(np.float32).astype(float)  # a NAMED_VALUE_FLOAT is float32
                pos, value = self.pos[:, self._others], level[:, self._others]
                fresh = np.ones_like(fresh)
            self._shared = SharedReadings(pos, value, fresh)
            shared = self._shared
        basis = np.broadcast_to(self.sensors, (*self.pos.shape[:2], *self.sensors.shape))
        return BatchObservation(values, np.ones(values.shape, dtype=bool), basis, self.pos, s.dt_s,
                                wind_ne_mps=wind, shared=shared)

    # ------------------------------------------------------------------ motion
    def _blocked(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """(E, R) the move crosses a wall, leaves the room or comes within a robot's diameter of
        another robot."""
        s = self.s
        n0, n1, e0, e1 = s.bounds_m
        r = s.robot_radius_m
        out = (end[..., 0] < n0 + r) | (end[..., 0] > n1 - r) | (end[..., 1] < e0 + r) | (end[..., 1] > e1 - r)
        if self.walls.shape[1]:
            # through a wall (a little beyond its ends too), or closer to one than the radius
            out |= crossings(start, end, self.walls, slack=0.02).any(-1)
            out |= (distance_to_walls(end, self.walls) < r).any(-1)
        if s.n_robots > 1:
            d = np.linalg.norm(end[:, :, None] - end[:, None], axis=-1)
            d[:, np.arange(s.n_robots), np.arange(s.n_robots)] = np.inf
            out |= (d < 2 * r).any(-1)
        return out

    def _keep_apart(self, vel: np.ndarray) -> np.ndarray:
        """vel (E, R, 2) through the separation layer's law: the part closing on each other robot
        faster than separation_caps allows at its gap removed (a few passes over the robots, as
        the envelope projects on each neighbour), a push apart inside the gap; then the
        envelope's speed bound. The envelope's give-way and boxed-in rules are not modelled (every robot
        here is flown, none landing), nor its tie-break for two at one spot (they cannot be:
        _blocked keeps them a robot's diameter apart)."""
        s = self.s
        limits = self.separation_limits()
        rel = self.pos[:, None, :, :] - self.pos[:, :, None, :]  # (E, R, R, 2): from robot i to robot j
        d = np.linalg.norm(rel, axis=-1)
        normal = rel / np.maximum(d, 1e-9)[..., None]
        caps = separation_caps(limits, d - s.min_separation_m - s.separation_buffer_m)
        caps[:, np.arange(s.n_robots), np.arange(s.n_robots)] = np.inf  # not from itself
        for _ in range(5):
            for j in range(s.n_robots):
                along = (vel * normal[:, :, j]).sum(-1)
                vel = vel - np.maximum(along - caps[:, :, j], 0.0)[..., None] * normal[:, :, j]
        # the envelope's hard bound, not the controller's speed: a push comes on top of the command
        speed = np.linalg.norm(vel, axis=-1, keepdims=True)
        return vel * np.minimum(1.0, s.max_speed_mps / np.maximum(speed, 1e-12))

    def separation_limits(self) -> EnvelopeLimits:
        s = self.s
        return EnvelopeLimits(max_speed_mps=s.max_speed_mps, min_separation_m=s.min_separation_m,
                              separation_buffer_m=s.separation_buffer_m, braking_decel_mps2=s.braking_decel_mps2,
                              response_time_s=s.response_time_s)

    def step(self, vel_ne_mps: np.ndarray) -> None:
        s = self.s
        speed = np.linalg.norm(vel_ne_mps, axis=-1, keepdims=True)
        vel = vel_ne_mps * np.minimum(1.0, s.speed_mps / np.maximum(speed, 1e-12))
        if self.walls.shape[1] and s.wall_slide:
            vel = slide_along_walls(self.pos, vel, self.walls, s.robot_radius_m + s.speed_mps * s.dt_s + 0.3,
                                    s.bounds_m)
        if s.min_separation_m is not None and s.n_robots > 1:
            vel = self._keep_apart(vel)
        active = ~self.done_episode()[:, None] & np.ones_like(self.reached)
        end = self.pos + np.where(active[..., None], vel * s.dt_s, 0.0)
        blocked = self._blocked(self.pos, end) & active
        self.collisions += blocked
        moved = active & ~blocked
        self.path += np.where(moved, np.linalg.norm(end - self.pos, axis=-1), 0.0)
        self.pos = np.where(moved[..., None], end, self.pos)
        self.t += s.dt_s
        self.plume.advance(s.dt_s)
        arrived = active & ~self.reached & (self.distance_to_source() <= s.success_radius_m)
        self.reach_time = np.where(arrived, self.t, self.reach_time)
        self.reach_path = np.where(arrived, self.path, self.reach_path)
        self.reached |= arrived
        self.trajectory.append(self.pos.copy())

    def done_episode(self) -> np.ndarray:
        return self.ended | self.reached.any(axis=1) if self.end_on_arrival else self.ended.copy()

    @property
    def over(self) -> bool:
        return self.t >= self.s.time_limit_s - 1e-9 or bool(self.done_episode().all())

    def metrics(self) -> dict:
        """Per episode: success, time to source (s), path efficiency of the first robot there."""
        success = self.reached.any(axis=1)
        first = np.argmin(np.where(self.reached, self.reach_time, np.inf), axis=1)
        e = np.arange(self.n_envs)
        # a start with no way to the source (walls across the room) has no efficiency, not 1
        eff = arrival_efficiency(self.start_distance[e, first], self.reach_path[e, first], self.s.success_radius_m)
        eff = np.where(success, eff, np.nan)
        return {"success": success, "time_s": np.where(success, self.reach_time[e, first], np.nan),
                "path_efficiency": eff, "collisions": self.collisions.sum(axis=1)}

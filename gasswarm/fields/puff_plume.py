"""PuffPlume: a time-varying, intermittent plume of Gaussian puffs, after Farrell et al. (2002),
"Filament-based atmospheric dispersion model to achieve short time-scale structure of odor
plumes", Environmental Fluid Mechanics 2.

Puffs leave the source at `release_rate_hz`, each carrying emission_rate / release_rate grams.
They are advected by the wind at their position plus each puff's own random walk
(`puff_walk_mps`, m/s^0.5: the variance of its displacement grows by walk^2 per second); their
radius grows by eddy diffusion, sigma^2 = sigma0^2 + 2 K t. The field is the sum of 3-D
Gaussian puffs, so it is patchy and intermittent as real plumes are (unlike the time-averaged
Gaussian plume). Puffs older than `max_age_s` are dropped and their mass counted as removed.

The wind is the mean wind plus a meander: Ornstein-Uhlenbeck processes (standard deviation
`meander_sigma_mps` per component, correlation time `meander_tau_s`). With no
`meander_region_m` one process moves the whole field (the plume snakes as a whole). With a
region (north_min, north_max, east_min, east_max), an independent process sits at each of its
four corners and the wind in between is their bilinear interpolation, as Farrell's wind model
has at its boundary, without its interior advection-diffusion solve: puffs in different parts
of the region then drift apart, and the plume widens as well as snakes.

Walls (`walls_m`, segments [n0, e0, n1, e1]), as indoors: within WALL_LAYER_M of a wall the
wind's part into it turns along it, towards the wall's nearer end when it blows square on (a
slip condition: the air goes round, with no wake or recirculation behind), and a puff that a
random step would still carry through is reflected.

One instance holds `n_plumes` independent plumes (their own wind and puffs, a source each at
source_ne_m + source_offsets_ne_m[i]) on one release schedule, so a batch of episodes steps at
once; `concentration` then takes points (n_plumes, ..., 2). Seeded by `rng`.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from gasswarm.fields.plumes import PlumeModel
from gasswarm.fields.walls import reflect_across_walls, slide_along_walls

WALL_LAYER_M = 1.0  # within this of a wall the wind turns along it


@dataclass(frozen=True)
class PuffDefaults:
    """The one set of a puff plume's defaults: PuffPlume's, the `plume: {kind: puff}` config's
    and the turbulent experiment's (TurbulentSetting) are these. The diffusivity was 0.05 in
    one and 0.02 in the others: 0.02, which the turbulent experiment and the live turbulent
    demo were measured with."""

    emission_rate_gps: float = 1.0
    release_rate_hz: float = 10.0
    wind_speed_mps: float = 1.0
    meander_sigma_mps: float = 0.3
    meander_tau_s: float = 5.0
    puff_walk_mps: float = 0.1
    sigma0_m: float = 0.1
    diffusivity_m2ps: float = 0.02
    max_age_s: float = 120.0
    warm_up_s: float = 60.0  # run before a flight so that the plume is established


PUFF = PuffDefaults()


class PuffPlume(PlumeModel):
    def __init__(self, source_ne_m=(0.0, 0.0), source_height_m: float = 5.0,
                 emission_rate_gps: float = PUFF.emission_rate_gps, release_rate_hz: float = PUFF.release_rate_hz,
                 wind_speed_mps: float = PUFF.wind_speed_mps, wind_from_deg: float = 270.0,
                 meander_sigma_mps: float = PUFF.meander_sigma_mps, meander_tau_s: float = PUFF.meander_tau_s,
                 puff_walk_mps: float = PUFF.puff_walk_mps, sigma0_m: float = PUFF.sigma0_m,
                 diffusivity_m2ps: float = PUFF.diffusivity_m2ps, max_age_s: float = PUFF.max_age_s,
                 substep_s: float = 0.1, rng: np.random.Generator | None = None,
                 meander_region_m: tuple[float, float, float, float] | None = None, walls_m=None,
                 n_plumes: int = 1, source_offsets_ne_m=None) -> None:
        for name, value in (("emission_rate_gps", emission_rate_gps), ("release_rate_hz", release_rate_hz),
                            ("meander_tau_s", meander_tau_s), ("sigma0_m", sigma0_m), ("max_age_s", max_age_s),
                            ("substep_s", substep_s), ("n_plumes", n_plumes)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if meander_region_m is not None and not (meander_region_m[0] < meander_region_m[1]
                                                 and meander_region_m[2] < meander_region_m[3]):
            raise ValueError(f"meander_region_m must be (north_min, north_max, east_min, east_max) with "
                             f"min < max, got {meander_region_m}")
        self.n_plumes = int(n_plumes)
        self.source_ne_m = np.asarray(source_ne_m, dtype=float)
        offsets = np.zeros((self.n_plumes, 2)) if source_offsets_ne_m is None else \
            np.asarray(source_offsets_ne_m, dtype=float).reshape(self.n_plumes, 2)
        self.sources_ne_m = self.source_ne_m + offsets  # (E, 2)
        self.source_height_m = float(source_height_m)
        self.puff_mass_g = emission_rate_gps / release_rate_hz
        self.release_period_s = 1.0 / release_rate_hz
        to = np.deg2rad(wind_from_deg) + np.pi
        self.mean_wind_ne = wind_speed_mps * np.array([np.cos(to), np.sin(to)])
        self.meander_sigma_mps, self.meander_tau_s = float(meander_sigma_mps), float(meander_tau_s)
        self.meander_region_m = meander_region_m
        self.puff_walk_mps = float(puff_walk_mps)
        self.sigma0_m, self.diffusivity = float(sigma0_m), float(diffusivity_m2ps)
        self.max_age_s, self.substep_s = float(max_age_s), float(substep_s)
        walls = np.zeros((0, 4)) if walls_m is None else np.asarray(walls_m, dtype=float)
        if walls.ndim == 2:
            walls = np.broadcast_to(walls, (self.n_plumes, *walls.shape))
        if walls.ndim != 3 or walls.shape[-1] != 4 or walls.shape[0] != self.n_plumes:
            raise ValueError(f"walls_m must be (K, 4) or ({self.n_plumes}, K, 4) rows of [n0, e0, n1, e1], "
                             f"got shape {walls.shape}")
        self.walls_m = walls
        self.rng = rng if rng is not None else np.random.default_rng()
        self.time_s = 0.0
        corners = 1 if meander_region_m is None else 4
        self._meander = np.zeros((self.n_plumes, corners, 2))  # OU state per plume and corner
        self._puffs = np.zeros((self.n_plumes, 0, 3))  # north, east, up (m)
        self.ages_s = np.zeros(0)
        self.released_g = 0.0
        self.removed_g = 0.0
        self._since_release_s = self.release_period_s  # the first puff leaves at t = 0
        self._lock = threading.Lock()  # the live bridge samples one plume from every vehicle's thread
        self._warmup_s = 0.0

    # ------------------------------------------------------------------ state
    @property
    def puffs(self) -> np.ndarray:
        """(P, 3) puff centres of a single plume; (E, P, 3) of a batch."""
        return self._puffs[0] if self.n_plumes == 1 else self._puffs

    @property
    def airborne_g(self) -> float:
        return self.puff_mass_g * len(self.ages_s)

    @property
    def meander_ne(self) -> np.ndarray:
        """The meander (m/s, NE) of a single plume's wind process (its first corner)."""
        return self._meander[0, 0]

    @property
    def wind_ne_mps(self) -> np.ndarray:
        """The wind at a single plume's source (m/s, NE)."""
        return self.wind_at(self.sources_ne_m[:, None, :])[0, 0]

    def wind_at(self, points_ne_m) -> np.ndarray:
        """The wind (m/s, NE) at points (E, M, 2) -> (E, M, 2)."""
        pts = np.asarray(points_ne_m, dtype=float)
        if self.meander_region_m is None:
            return np.broadcast_to(self.mean_wind_ne + self._meander[:, :1, :], pts.shape).copy()
        n0, n1, e0, e1 = self.meander_region_m
        fn = np.clip((pts[..., 0] - n0) / (n1 - n0), 0.0, 1.0)[..., None]
        fe = np.clip((pts[..., 1] - e0) / (e1 - e0), 0.0, 1.0)[..., None]
        c = self._meander[:, None]  # corners: (n0, e0), (n0, e1), (n1, e0), (n1, e1)
        return self.mean_wind_ne + ((1 - fn) * ((1 - fe) * c[:, :, 0] + fe * c[:, :, 1])
                                    + fn * ((1 - fe) * c[:, :, 2] + fe * c[:, :, 3]))

    def wind_at_point(self, pos_ne_m) -> np.ndarray:
        """The wind at one point of a single plume (m/s, NE)."""
        with self._lock:
            return self.wind_at(np.asarray(pos_ne_m, dtype=float).reshape(1, 1, 2))[0, 0]

    def meander_sigma_at(self, point_ne_m) -> float:
        """The standard deviation of each wind component at a point: sigma times the norm of
        its bilinear weights (sigma itself with one process for the whole field)."""
        if self.meander_region_m is None:
            return self.meander_sigma_mps
        n0, n1, e0, e1 = self.meander_region_m
        fn = float(np.clip((point_ne_m[0] - n0) / (n1 - n0), 0, 1))
        fe = float(np.clip((point_ne_m[1] - e0) / (e1 - e0), 0, 1))
        w = np.array([(1 - fn) * (1 - fe), (1 - fn) * fe, fn * (1 - fe), fn * fe])
        return self.meander_sigma_mps * float(np.linalg.norm(w))

    # ------------------------------------------------------------------ time
    def warm_up(self, duration_s: float) -> None:
        """Run the plume for `duration_s` before time zero, so it is established when a flight
        starts; advance_to() then counts from the end of the warm-up."""
        self.advance(duration_s)
        self._warmup_s += duration_s

    def advance_to(self, time_s: float) -> None:
        """Whole substeps only, up to the last one at or before time_s: however often it is
        called, the plume goes through the same steps and random draws, so bridges in
        separate processes (one per drone) that share a seed see the same plume."""
        with self._lock:
            steps = int(np.floor((time_s + self._warmup_s - self.time_s) / self.substep_s + 1e-9))
            for _ in range(max(steps, 0)):
                self._substep(self.substep_s)

    def advance(self, dt_s: float) -> None:
        with self._lock:
            self._advance(dt_s)

    def _advance(self, dt_s: float) -> None:
        remaining = float(dt_s)
        while remaining > 1e-12:
            h = min(self.substep_s, remaining)
            self._substep(h)
            remaining -= h

    def _substep(self, h: float) -> None:
        rng, E = self.rng, self.n_plumes
        a = np.exp(-h / self.meander_tau_s)  # exact OU update keeps the stationary sigma
        self._meander = a * self._meander + self.meander_sigma_mps * np.sqrt(1 - a * a) * rng.normal(size=self._meander.shape)
        if len(self.ages_s):
            before = self._puffs[..., :2]
            walk = self.puff_walk_mps * np.sqrt(h) * rng.normal(size=before.shape)
            wind = slide_along_walls(before, self.wind_at(before), self.walls_m, WALL_LAYER_M)
            after = before + wind * h + walk
            self._puffs[..., :2] = reflect_across_walls(before, after, self.walls_m)
            self.ages_s += h
        self._since_release_s += h
        while self._since_release_s >= self.release_period_s:
            self._since_release_s -= self.release_period_s
            start = np.concatenate([self.sources_ne_m, np.full((E, 1), self.source_height_m)], axis=1)[:, None]
            self._puffs = np.concatenate([self._puffs, start], axis=1)
            self.ages_s = np.append(self.ages_s, self._since_release_s)
            self.released_g += self.puff_mass_g
        old = self.ages_s > self.max_age_s
        if old.any():
            self.removed_g += self.puff_mass_g * int(old.sum())
            self._puffs, self.ages_s = self._puffs[:, ~old], self.ages_s[~old]
        self.time_s += h

    # ------------------------------------------------------------------ field
    def puff_sigmas_m(self) -> np.ndarray:
        return np.sqrt(self.sigma0_m**2 + 2.0 * self.diffusivity * self.ages_s)

    def distance_to_source(self, points_ne_m: np.ndarray) -> np.ndarray:
        if self.n_plumes == 1:
            return super().distance_to_source(points_ne_m)
        rel = np.asarray(points_ne_m, dtype=float)
        rel = rel - self.sources_ne_m.reshape(self.n_plumes, *([1] * (rel.ndim - 2)), 2)
        return np.hypot(rel[..., 0], rel[..., 1])

    def concentration(self, points_ne_m, height_m=0.0, chunk: int = 4096) -> np.ndarray:
        """Sum of the puffs at points (..., 2) (a batch: (n_plumes, ..., 2)) and height (m above
        ground), in mg/m^3."""
        pts = np.asarray(points_ne_m, dtype=float)
        if self.n_plumes == 1:
            return self._concentration(pts[None], height_m, chunk)[0]
        if pts.shape[0] != self.n_plumes:
            raise ValueError(f"a batch of {self.n_plumes} plumes takes points ({self.n_plumes}, ..., 2), got {pts.shape}")
        return self._concentration(pts, height_m, chunk)

    def _concentration(self, pts: np.ndarray, height_m, chunk: int) -> np.ndarray:
        shape = pts.shape[:-1]
        flat = pts.reshape(self.n_plumes, -1, 2)
        z = np.broadcast_to(np.asarray(height_m, dtype=float), shape).reshape(self.n_plumes, -1)
        out = np.zeros(flat.shape[:2])
        with self._lock:
            puffs, sig2 = self._puffs.copy(), self.puff_sigmas_m() ** 2
        if not len(sig2):
            return out.reshape(shape)
        norm = self.puff_mass_g * 1e3 / (2.0 * np.pi * sig2) ** 1.5
        for i in range(0, flat.shape[1], chunk):  # bounded memory for many points x many puffs
            d2 = ((flat[:, i:i + chunk, None, :] - puffs[:, None, :, :2]) ** 2).sum(axis=-1)
            d2 += (z[:, i:i + chunk, None] - puffs[:, None, :, 2]) ** 2
            out[:, i:i + chunk] = (norm * np.exp(-d2 / (2.0 * sig2))).sum(axis=-1)
        return out.reshape(shape)

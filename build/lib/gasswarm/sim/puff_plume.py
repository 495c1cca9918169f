"""PuffPlume: a time-varying, intermittent plume of Gaussian puffs, after Farrell et al. (2002),
"Filament-based atmospheric dispersion model to achieve short time-scale structure of odor
plumes", Environmental Fluid Mechanics 2.

Puffs leave the source at `release_rate_hz`, each carrying emission_rate / release_rate grams.
They are advected by a wind that is the mean wind plus coloured-noise meandering (an
Ornstein-Uhlenbeck process per component, standard deviation `meander_sigma_mps`, correlation
time `meander_tau_s`), plus each puff's own small random walk; their radius grows by eddy
diffusion, sigma^2 = sigma0^2 + 2 K t. The field is the sum of 3-D Gaussian puffs, so it is
patchy and intermittent as real plumes are (unlike the time-averaged Gaussian plume). Puffs
older than `max_age_s` are dropped and their mass counted as removed. Seeded by `rng`.
Simplified from Farrell: the wind is uniform in space (no grid wind field) and there is no
ground reflection.
"""

from __future__ import annotations

import threading

import numpy as np

from gasswarm.sim.plumes import PlumeModel


class PuffPlume(PlumeModel):
    def __init__(self, source_ne_m=(0.0, 0.0), source_height_m: float = 5.0, emission_rate_gps: float = 1.0,
                 release_rate_hz: float = 10.0, wind_speed_mps: float = 1.0, wind_from_deg: float = 270.0,
                 meander_sigma_mps: float = 0.3, meander_tau_s: float = 5.0, puff_walk_mps: float = 0.1,
                 sigma0_m: float = 0.1, diffusivity_m2ps: float = 0.05, max_age_s: float = 120.0,
                 substep_s: float = 0.1, rng: np.random.Generator | None = None) -> None:
        for name, value in (("emission_rate_gps", emission_rate_gps), ("release_rate_hz", release_rate_hz),
                            ("meander_tau_s", meander_tau_s), ("sigma0_m", sigma0_m), ("max_age_s", max_age_s),
                            ("substep_s", substep_s)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        self.source_ne_m = np.asarray(source_ne_m, dtype=float)
        self.source_height_m = float(source_height_m)
        self.puff_mass_g = emission_rate_gps / release_rate_hz
        self.release_period_s = 1.0 / release_rate_hz
        to = np.deg2rad(wind_from_deg) + np.pi
        self.mean_wind_ne = wind_speed_mps * np.array([np.cos(to), np.sin(to)])
        self.meander_sigma_mps, self.meander_tau_s = float(meander_sigma_mps), float(meander_tau_s)
        self.puff_walk_mps = float(puff_walk_mps)
        self.sigma0_m, self.diffusivity = float(sigma0_m), float(diffusivity_m2ps)
        self.max_age_s, self.substep_s = float(max_age_s), float(substep_s)
        self.rng = rng if rng is not None else np.random.default_rng()
        self.time_s = 0.0
        self.meander_ne = np.zeros(2)
        self.puffs = np.zeros((0, 3))  # north, east, up (m)
        self.ages_s = np.zeros(0)
        self.released_g = 0.0
        self.removed_g = 0.0
        self._since_release_s = self.release_period_s  # the first puff leaves at t = 0
        self._lock = threading.Lock()  # the live bridge samples one plume from every vehicle's thread
        self._warmup_s = 0.0

    @property
    def airborne_g(self) -> float:
        return self.puff_mass_g * len(self.ages_s)

    @property
    def wind_ne_mps(self) -> np.ndarray:
        return self.mean_wind_ne + self.meander_ne

    def warm_up(self, duration_s: float) -> None:
        """Run the plume for `duration_s` before time zero, so it is established when a flight
        starts; advance_to() then counts from the end of the warm-up."""
        self.advance(duration_s)
        self._warmup_s += duration_s

    def advance_to(self, time_s: float) -> None:
        with self._lock:
            target = time_s + self._warmup_s
            if target > self.time_s:
                self._advance(target - self.time_s)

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
        rng = self.rng
        a = np.exp(-h / self.meander_tau_s)  # exact OU update keeps the stationary sigma
        self.meander_ne = a * self.meander_ne + self.meander_sigma_mps * np.sqrt(1 - a * a) * rng.normal(size=2)
        if len(self.ages_s):
            walk = self.puff_walk_mps * np.sqrt(h) * rng.normal(size=(len(self.ages_s), 2))
            self.puffs[:, :2] += self.wind_ne_mps * h + walk
            self.ages_s += h
        self._since_release_s += h
        while self._since_release_s >= self.release_period_s:
            self._since_release_s -= self.release_period_s
            start = np.array([[*self.source_ne_m, self.source_height_m]])
            self.puffs = np.concatenate([self.puffs, start])
            self.ages_s = np.append(self.ages_s, self._since_release_s)
            self.released_g += self.puff_mass_g
        old = self.ages_s > self.max_age_s
        if old.any():
            self.removed_g += self.puff_mass_g * int(old.sum())
            self.puffs, self.ages_s = self.puffs[~old], self.ages_s[~old]
        self.time_s += h

    def puff_sigmas_m(self) -> np.ndarray:
        return np.sqrt(self.sigma0_m**2 + 2.0 * self.diffusivity * self.ages_s)

    def concentration(self, points_ne_m, height_m=0.0, chunk: int = 4096) -> np.ndarray:
        """Sum of the puffs at points (..., 2) and height (m above ground), in mg/m^3."""
        pts = np.asarray(points_ne_m, dtype=float)
        shape = pts.shape[:-1]
        flat = pts.reshape(-1, 2)
        z = np.broadcast_to(np.asarray(height_m, dtype=float), shape).reshape(-1)
        out = np.zeros(len(flat))
        with self._lock:
            puffs, sig2 = self.puffs.copy(), self.puff_sigmas_m() ** 2
        if not len(sig2):
            return out.reshape(shape)
        norm = self.puff_mass_g * 1e3 / (2.0 * np.pi * sig2) ** 1.5
        for i in range(0, len(flat), chunk):  # bounded memory for many points x many puffs
            d2 = ((flat[i:i + chunk, None, :] - puffs[None, :, :2]) ** 2).sum(axis=-1)
            d2 += (z[i:i + chunk, None] - puffs[None, :, 2]) ** 2
            out[i:i + chunk] = (norm * np.exp(-d2 / (2.0 * sig2))).sum(axis=1)
        return out.reshape(shape)

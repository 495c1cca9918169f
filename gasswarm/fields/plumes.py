"""Plume models: the concentration field a simulated sensor samples.

Two models behind one interface:
- `SqrtDistancePlume`, the paper's static field (Eq. 2): s = alpha * sqrt(beta - d) + gamma.
- `GaussianPlume`, a steady continuous point release advected by a constant wind, with Briggs
  rural dispersion coefficients and ground reflection.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from gasswarm.core.calibration import DEFAULT_ALPHA, DEFAULT_BETA, DEFAULT_GAMMA, Eq2Calibration
from gasswarm.core.rotation import body_to_ne

# Briggs (1973) rural dispersion coefficients, x in metres: (ay, az, bz, pz) with
# sigma_y = ay x (1 + 1e-4 x)^-1/2 and sigma_z = az x (1 + bz x)^pz.
BRIGGS_RURAL = {
    "A": (0.22, 0.20, 0.0, 0.0),
    "B": (0.16, 0.12, 0.0, 0.0),
    "C": (0.11, 0.08, 0.0002, -0.5),
    "D": (0.08, 0.06, 0.0015, -0.5),
    "E": (0.06, 0.03, 0.0003, -1.0),
    "F": (0.04, 0.016, 0.0003, -1.0),
}


class PlumeModel(ABC):
    """A scalar field over the local NED frame."""

    source_ne_m: np.ndarray

    @abstractmethod
    def concentration(self, points_ne_m: np.ndarray, height_m: float | np.ndarray = 0.0) -> np.ndarray:
        """Field value at points (..., 2) [north, east] in metres, at `height_m` above ground."""

    def distance_to_source(self, points_ne_m: np.ndarray) -> np.ndarray:
        rel = np.asarray(points_ne_m, dtype=float) - self.source_ne_m
        rn, re = rel[..., 0], rel[..., 1]
        return np.sqrt(rn * rn + re * re)  # not np.hypot: 3x slower, and this is the batch hot path

    def wind_at_point(self, pos_ne_m) -> np.ndarray | None:
        """The wind (m/s, NE, the way it blows) at one point, as an anemometer there reads it;
        None for a field with no wind (the paper's Eq. 2)."""
        return None

    def advance(self, dt_s: float) -> None:
        """Let `dt_s` seconds pass (a steady field ignores it)."""

    def advance_to(self, time_s: float) -> None:
        """Bring the field to `time_s` (s since it started), if it is behind; never backwards."""

    def sample_on_vehicle(self, positions_body_m: np.ndarray, pos_ne_m: np.ndarray, yaw_rad: float,
                          height_m: float, time_s: float) -> np.ndarray:
        """The field at time_s at sensors mounted at positions_body_m (N, 2) on a vehicle at
        pos_ne_m and yaw, height_m above ground: the simulated array's and the emulated CAN
        board's reading before noise."""
        self.advance_to(time_s)
        return self.concentration(np.asarray(pos_ne_m, dtype=float) + body_to_ne(positions_body_m, yaw_rad), height_m)


class SqrtDistancePlume(PlumeModel):
    """The paper's Eq. 2: s = alpha * sqrt(beta - d) + gamma, d the distance to the source (m).

    Defaults give s(0 m) = 1000 and s(50 m) = 100, the paper's 100-1000 range. Beyond d = beta
    the square root has no real value: the field is flat at gamma there.
    """

    def __init__(self, source_ne_m=(0.0, 0.0), alpha: float = DEFAULT_ALPHA, beta: float = DEFAULT_BETA,
                 gamma: float = DEFAULT_GAMMA) -> None:
        self.source_ne_m = np.asarray(source_ne_m, dtype=float)
        self.fit = Eq2Calibration(alpha, beta, gamma)

    def concentration(self, points_ne_m, height_m=0.0):
        return self.fit.value(self.distance_to_source(points_ne_m))

    def distance_from_value(self, value) -> np.ndarray:
        """Eq. 2 inverted: the sensor-to-source distance (m) a reading implies, clipped to [0, beta]."""
        return self.fit.distance(value)


class GaussianPlume(PlumeModel):
    """Steady Gaussian plume of a continuous point release, in mg/m^3.

    C = Q / (2 pi u sy sz) * exp(-y^2 / 2 sy^2) * [exp(-(z-H)^2 / 2 sz^2) + exp(-(z+H)^2 / 2 sz^2)]
    with x downwind and y crosswind of the source, H the release height and z the sampling
    height. sy, sz grow with x (Briggs rural, stability class A-F) from an initial spread
    `sigma0_m`, which keeps the field finite at the source. Upwind of the source C = 0.
    """

    def __init__(self, source_ne_m=(0.0, 0.0), source_height_m: float = 5.0,
                 emission_rate_gps: float = 1.0, wind_speed_mps: float = 2.0,
                 wind_from_deg: float = 270.0, stability: str = "D", sigma0_m: float = 0.5) -> None:
        if wind_speed_mps <= 0:
            raise ValueError(f"wind_speed_mps must be > 0 for a Gaussian plume, got {wind_speed_mps}")
        if stability not in BRIGGS_RURAL:
            raise ValueError(f"stability must be one of {sorted(BRIGGS_RURAL)}, got {stability!r}")
        self.source_ne_m = np.asarray(source_ne_m, dtype=float)
        self.source_height_m = float(source_height_m)
        self.q_gps = float(emission_rate_gps)
        self.u_mps = float(wind_speed_mps)
        self.stability = stability
        self.sigma0_m = float(sigma0_m)
        to = np.deg2rad(wind_from_deg) + np.pi  # the wind blows *towards* this bearing
        self.downwind_ne = np.array([np.cos(to), np.sin(to)])
        self.crosswind_ne = np.array([-self.downwind_ne[1], self.downwind_ne[0]])

    def wind_at_point(self, pos_ne_m) -> np.ndarray:
        return self.u_mps * self.downwind_ne

    def sigmas_m(self, x_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ay, az, bz, pz = BRIGGS_RURAL[self.stability]
        x = np.clip(x_m, 0.0, None)
        sy = self.sigma0_m + ay * x / np.sqrt(1.0 + 1e-4 * x)
        sz = self.sigma0_m + az * x * (1.0 + bz * x) ** pz
        return sy, sz

    def concentration(self, points_ne_m, height_m=0.0):
        rel = np.asarray(points_ne_m, dtype=float) - self.source_ne_m
        x = rel @ self.downwind_ne
        y = rel @ self.crosswind_ne
        z = np.asarray(height_m, dtype=float)
        sy, sz = self.sigmas_m(x)
        h = self.source_height_m
        vertical = np.exp(-((z - h) ** 2) / (2 * sz**2)) + np.exp(-((z + h) ** 2) / (2 * sz**2))
        c_gm3 = self.q_gps / (2 * np.pi * self.u_mps * sy * sz) * np.exp(-(y**2) / (2 * sy**2)) * vertical
        return np.where(x > 0.0, c_gm3 * 1e3, 0.0)

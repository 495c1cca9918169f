"""SensorGeometry and SensorFrame: what a gas-sensor array is and what it yields each tick."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gasswarm.core.rotation import body_to_ne, ring_directions, unit_vectors


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class SensorGeometry:
    """Sensor positions in the body frame (x forward, y right), metres, shape (N, 2)."""

    positions_body_m: np.ndarray

    def __post_init__(self) -> None:
        p = np.asarray(self.positions_body_m, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"sensor positions must have shape (N, 2), got {p.shape}")
        object.__setattr__(self, "positions_body_m", _frozen(p))

    @classmethod
    def ring(cls, count: int, radius_m: float, phase_deg: float = 0.0) -> "SensorGeometry":
        """The paper's standard model: `count` sensors dividing a circle of `radius_m` equally."""
        return cls(radius_m * ring_directions(count, np.deg2rad(phase_deg)))

    @classmethod
    def at_angles(cls, angles_deg, radius_m: float) -> "SensorGeometry":
        """Sensors on a circle of `radius_m` at these bearings (degrees from the nose, towards
        the right): the paper's random formation, one draw of it."""
        return cls(radius_m * unit_vectors(np.radians(np.asarray(angles_deg, dtype=float))))

    @property
    def angles_deg(self) -> np.ndarray:
        """Each sensor's bearing from the frame's centre, degrees in [0, 360) from the nose."""
        p = self.positions_body_m
        return np.degrees(np.arctan2(p[:, 1], p[:, 0])) % 360.0

    @property
    def count(self) -> int:
        return self.positions_body_m.shape[0]

    @property
    def basis_sum_m(self) -> np.ndarray:
        """Sum of the basis vectors (centre to sensor); the vector-sum method needs it zero."""
        return self.positions_body_m.sum(axis=0)

    @property
    def radius_m(self) -> float:
        return float(np.max(np.linalg.norm(self.positions_body_m, axis=1)))

    def positions_ned_m(self, centre_ne_m: np.ndarray, yaw_rad: float) -> np.ndarray:
        """Sensor positions (N, 2) in the local NED frame for a vehicle at `centre_ne_m` and yaw."""
        return np.asarray(centre_ne_m, dtype=float) + self.rotate_to_ned(yaw_rad)

    def rotate_to_ned(self, yaw_rad: float) -> np.ndarray:
        """Basis vectors (N, 2) rotated from the body frame into north-east axes."""
        return body_to_ne(self.positions_body_m, yaw_rad)


@dataclass(frozen=True)
class SensorFrame:
    """One reading of the whole array. Immutable.

    time_s: vehicle time of the reading (s). raw: values as the sensors report them.
    values: calibrated values (concentration units of the backend). valid: per-sensor validity;
    an invalid sensor's value must not be used. age_s: per-sensor time since its reading was
    taken, when the backend knows it. distance_m: per-sensor sensor-to-source distance from the
    sensor's own Eq. 2 calibration, when the backend has one. wind_ne_mps: the wind (m/s,
    north-east, the way it blows) from the array's anemometer, when it has one.
    """

    time_s: float
    raw: np.ndarray
    values: np.ndarray
    valid: np.ndarray
    geometry: SensorGeometry = field(repr=False)
    age_s: np.ndarray | None = None
    distance_m: np.ndarray | None = None
    wind_ne_mps: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.geometry.count
        for name in ("raw", "values", "valid"):
            a = np.asarray(getattr(self, name))
            if a.shape != (n,):
                raise ValueError(f"SensorFrame.{name} must have shape ({n},), got {a.shape}")
        object.__setattr__(self, "raw", _frozen(self.raw))
        object.__setattr__(self, "values", _frozen(self.values))
        for name in ("age_s", "distance_m", "wind_ne_mps"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _frozen(getattr(self, name)))
        valid = np.array(self.valid, dtype=bool)
        valid.setflags(write=False)
        object.__setattr__(self, "valid", valid)

    @property
    def valid_count(self) -> int:
        return int(self.valid.sum())

    def mean_valid(self) -> float:
        """Mean calibrated value over the valid sensors (nan when none is valid)."""
        return float(self.values[self.valid].mean()) if self.valid.any() else float("nan")

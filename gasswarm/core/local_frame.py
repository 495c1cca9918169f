"""LocalFrame: one shared NED frame for the whole swarm, from a configured geodetic origin.

Each autopilot's LOCAL_POSITION_NED is relative to its own EKF origin, so the swarm's positions
come from GLOBAL_POSITION_INT converted here (WGS84). `to_ned` runs for every position report
of every vehicle (500 a second at 50 vehicles), so the origin's ECEF position and rotation are
computed once and each report costs one ECEF conversion and a 3x3 product; it agrees with
pymap3d.geodetic2ned to well under a millimetre (tests/core/test_local_frame.py), and pymap3d
does the rarer inverse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymap3d

WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3


def _ecef(lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
    return np.array([(n + alt_m) * c * math.cos(lon), (n + alt_m) * c * math.sin(lon),
                     (n * (1.0 - WGS84_E2) + alt_m) * s])


@dataclass(frozen=True)
class LocalFrame:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    _origin_ecef: np.ndarray = field(init=False, repr=False, compare=False)
    _ecef_to_ned: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        lat, lon = math.radians(self.lat_deg), math.radians(self.lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        rot = np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0], [-cl * co, -cl * so, -sl]])
        object.__setattr__(self, "_origin_ecef", _ecef(self.lat_deg, self.lon_deg, self.alt_amsl_m))
        object.__setattr__(self, "_ecef_to_ned", rot)

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        """Geodetic point -> (north, east, down) metres from the origin."""
        return self._ecef_to_ned @ (_ecef(lat_deg, lon_deg, alt_amsl_m) - self._origin_ecef)

    def to_geodetic(self, north_m: float, east_m: float, down_m: float = 0.0) -> tuple[float, float, float]:
        """(north, east, down) metres from the origin -> (lat_deg, lon_deg, alt_amsl_m)."""
        lat, lon, alt = pymap3d.ned2geodetic(north_m, east_m, down_m, self.lat_deg, self.lon_deg, self.alt_amsl_m)
        return float(lat), float(lon), float(alt)

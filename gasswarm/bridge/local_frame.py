"""LocalFrame: one shared NED frame for the whole swarm, from a configured geodetic origin.

Each autopilot's LOCAL_POSITION_NED is relative to its own EKF origin, so the swarm's positions
come from GLOBAL_POSITION_INT converted here (pymap3d, WGS84).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True)
class LocalFrame:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        """Geodetic point -> (north, east, down) metres from the origin."""
        n, e, d = pymap3d.geodetic2ned(lat_deg, lon_deg, alt_amsl_m, self.lat_deg, self.lon_deg, self.alt_amsl_m)
        return np.array([n, e, d], dtype=float)

    def to_geodetic(self, north_m: float, east_m: float, down_m: float = 0.0) -> tuple[float, float, float]:
        """(north, east, down) metres from the origin -> (lat_deg, lon_deg, alt_amsl_m)."""
        lat, lon, alt = pymap3d.ned2geodetic(north_m, east_m, down_m, self.lat_deg, self.lon_deg, self.alt_amsl_m)
        return float(lat), float(lon), float(alt)

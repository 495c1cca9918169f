"""LocalFrame: one shared NED frame for the whole swarm, from a configured geodetic origin.

Each autopilot's LOCAL_POSITION_NED is relative to its own EKF origin, so the swarm's positions
come from GLOBAL_POSITION_INT converted here (WGS84). `to_ned` runs for every position report
of every vehicle (500 a second at 50 vehicles), so the origin's ECEF position and rotation are
computed once and each report costs one ECEF conversion and a 3x3 product. The inverse runs
for every position the mock autopilot sends (2,500 a second at 250 vehicles): pymap3d's
ned2geodetic costs about 180 us a call on scalars, so it is Heikkinen's closed form here (exact,
no iteration, ~4 us). Both agree with pymap3d to well under a millimetre
(tests/core/test_local_frame.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3
WGS84_B_M = WGS84_A_M * math.sqrt(1.0 - WGS84_E2)
_EP2 = (WGS84_A_M ** 2 - WGS84_B_M ** 2) / WGS84_B_M ** 2


def _ecef(lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
    return np.array([(n + alt_m) * c * math.cos(lon), (n + alt_m) * c * math.sin(lon),
                     (n * (1.0 - WGS84_E2) + alt_m) * s])


def _geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """ECEF (m) -> (lat_deg, lon_deg, alt_m): Heikkinen (1982), the closed form of Ferrari's
    solution (e.g. Zhu 1994, IEEE Trans. Aerosp. Electron. Syst. 30(3))."""
    a, b, e2 = WGS84_A_M, WGS84_B_M, WGS84_E2
    p2 = x * x + y * y
    p = math.sqrt(p2)
    if p < 1e-3:  # on the polar axis: the formula's latitude is 0/0
        return math.copysign(90.0, z), 0.0, abs(z) - b
    z2 = z * z
    f = 54.0 * b * b * z2
    g = p2 + (1.0 - e2) * z2 - e2 * (a * a - b * b)
    c = e2 * e2 * f * p2 / (g * g * g)
    s = (1.0 + c + math.sqrt(c * c + 2.0 * c)) ** (1.0 / 3.0)
    k = s + 1.0 + 1.0 / s
    pp = f / (3.0 * k * k * g * g)
    q = math.sqrt(1.0 + 2.0 * e2 * e2 * pp)
    r0 = -pp * e2 * p / (1.0 + q) + math.sqrt(max(0.5 * a * a * (1.0 + 1.0 / q) - pp * (1.0 - e2) * z2 / (q * (1.0 + q))
                                                  - 0.5 * pp * p2, 0.0))
    t = p - e2 * r0
    u = math.sqrt(t * t + z2)
    v = math.sqrt(t * t + (1.0 - e2) * z2)
    z0 = b * b * z / (a * v)
    return (math.degrees(math.atan2(z + _EP2 * z0, p)), math.degrees(math.atan2(y, x)),
            u * (1.0 - b * b / (a * v)))


@dataclass(frozen=True)
class LocalFrame:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    _origin_ecef: np.ndarray = field(init=False, repr=False, compare=False)
    _ecef_to_ned: np.ndarray = field(init=False, repr=False, compare=False)
    _to_ecef: tuple = field(init=False, repr=False, compare=False)  # origin and rotation as floats

    def __post_init__(self):
        lat, lon = math.radians(self.lat_deg), math.radians(self.lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        rot = np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0], [-cl * co, -cl * so, -sl]])
        object.__setattr__(self, "_origin_ecef", _ecef(self.lat_deg, self.lon_deg, self.alt_amsl_m))
        object.__setattr__(self, "_ecef_to_ned", rot)
        # floats, not numpy: indexing an array costs more than the arithmetic
        object.__setattr__(self, "_to_ecef", (*map(float, self._origin_ecef), *map(float, rot.ravel())))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        """Geodetic point -> (north, east, down) metres from the origin."""
        return self._ecef_to_ned @ (_ecef(lat_deg, lon_deg, alt_amsl_m) - self._origin_ecef)

    def to_geodetic(self, north_m: float, east_m: float, down_m: float = 0.0) -> tuple[float, float, float]:
        """(north, east, down) metres from the origin -> (lat_deg, lon_deg, alt_amsl_m)."""
        # the rotation is orthonormal: its transpose takes NED to ECEF
        x, y, z, r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._to_ecef
        return _geodetic(x + r00 * north_m + r10 * east_m + r20 * down_m,
                         y + r01 * north_m + r11 * east_m + r21 * down_m,
                         z + r02 * north_m + r12 * east_m + r22 * down_m)

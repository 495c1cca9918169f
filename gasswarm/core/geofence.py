"""Geofences: regions of the shared NE plane (metres), with the signed distance to their
boundary that the safety envelope's fence layer steers on."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.path import Path as PolygonPath


class Geofence:
    """A region of the shared NE plane (metres)."""

    def inside(self, pos_ne_m: np.ndarray) -> bool:
        raise NotImplementedError

    def boundary(self, pos_ne_m: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """(signed distance inside the fence, outward unit normal) for each nearby piece of
        boundary: positive inside, negative outside."""
        raise NotImplementedError


@dataclass(frozen=True)
class CircleFence(Geofence):
    centre_ne_m: tuple[float, float]
    radius_m: float

    def inside(self, pos_ne_m):
        return float(np.linalg.norm(np.asarray(pos_ne_m) - self.centre_ne_m)) <= self.radius_m

    def boundary(self, pos_ne_m):
        r = np.asarray(pos_ne_m, dtype=float) - self.centre_ne_m
        d = float(np.linalg.norm(r))
        normal = r / d if d > 1e-9 else np.array([1.0, 0.0])
        return [(self.radius_m - d, normal)]


@dataclass(frozen=True)
class PolygonFence(Geofence):
    vertices_ne_m: tuple[tuple[float, float], ...]
    _path: PolygonPath = field(init=False, repr=False, compare=False)
    _winding: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if len(self.vertices_ne_m) < 3:
            raise ValueError(f"a polygon fence needs at least 3 vertices, got {len(self.vertices_ne_m)}")
        v = np.asarray(self.vertices_ne_m, dtype=float)
        object.__setattr__(self, "_path", PolygonPath(v))
        # sign of the shoelace area in (north, east): +1 when the right-hand normal of each edge
        # points out of the polygon
        area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        if abs(area2) < 1e-12:
            raise ValueError("a polygon fence needs a non-zero area; its vertices are collinear")
        object.__setattr__(self, "_winding", 1.0 if area2 > 0 else -1.0)

    def inside(self, pos_ne_m):
        return bool(self._path.contains_point(tuple(pos_ne_m)))

    def boundary(self, pos_ne_m):
        p = np.asarray(pos_ne_m, dtype=float)
        sign = 1.0 if self.inside(p) else -1.0
        v = np.asarray(self.vertices_ne_m, dtype=float)
        out = []
        for a, b in zip(v, np.roll(v, -1, axis=0)):
            ab = b - a
            t = float(np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-12), 0.0, 1.0))
            nearest = a + t * ab
            gap = p - nearest
            d = float(np.linalg.norm(gap))
            if d > 1e-9:
                normal = -sign * gap / d  # from the vehicle towards the edge when inside
            else:  # on the edge: the outward normal, whichever way the vertices wind
                normal = self._winding * np.array([ab[1], -ab[0]]) / max(float(np.linalg.norm(ab)), 1e-12)
            out.append((sign * d, normal))
        return out

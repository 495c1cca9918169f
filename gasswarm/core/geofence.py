"""Geofences: regions of the shared NE plane (metres), and the distance and direction from a
position to each of their edges that the safety envelope's fence layer steers on.

Every fence is a closed chain of straight edges: a polygon's own, and for a circle the
circumscribed regular polygon of CIRCLE_EDGES sides (it leaves the circle by at most
R (1 / cos(pi / N) - 1): 5 cm at 40 m, inside the 1 m stand-off), so that one rule, one edge at a time and all edges at
once, holds for both."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.path import Path as PolygonPath

CIRCLE_EDGES = 64


@dataclass(frozen=True)
class EdgeDistances:
    """From one position to every edge of a fence (one row per edge)."""

    distance_m: np.ndarray  # to the nearest point of the edge (segment), >= 0
    towards: np.ndarray  # (k, 2) unit vector from the position to that point (on an edge: the outward normal)
    nearest_ne_m: np.ndarray  # (k, 2) that point


def nearest_on_segments(pos_ne_m, starts: np.ndarray, spans: np.ndarray, span_sq: np.ndarray,
                        on_segment: np.ndarray) -> EdgeDistances:
    """From one position to each segment starts + t spans (t in [0, 1]; (k, 2) arrays, span_sq
    their squared lengths): the nearest point, its distance and the unit vector to it
    (`on_segment` (k, 2) where the position lies on the segment itself). A fence's edges and a
    site's walls (core/walls.py) are both such segments."""
    p = np.asarray(pos_ne_m, dtype=float)[:2]
    t = np.clip(((p - starts) * spans).sum(-1) / span_sq, 0.0, 1.0)
    nearest = starts + t[:, None] * spans
    gap = nearest - p
    d = np.hypot(gap[:, 0], gap[:, 1])
    towards = np.array(on_segment, dtype=float, copy=True)
    far = d > 1e-9
    towards[far] = gap[far] / d[far, None]
    return EdgeDistances(d, towards, nearest)


class Geofence:
    """A region of the shared NE plane (metres), bounded by straight edges."""

    def inside(self, pos_ne_m: np.ndarray) -> bool:
        raise NotImplementedError

    def vertices(self) -> np.ndarray:
        """(k, 2) the corners of the edges, in order (the last edge closes back to the first)."""
        raise NotImplementedError

    def edges(self, pos_ne_m: np.ndarray) -> EdgeDistances:
        """Distance and direction to every edge: the nearest point of each segment, so that a
        straight move whose component towards it stays below the distance cannot cross it,
        whatever the polygon's shape (the nearest point of a segment q has (x - p).(q - p) >=
        |q - p|^2 for every point x of it)."""
        return nearest_on_segments(pos_ne_m, self._starts, self._spans, self._span_sq, self._outward)

    def clearance_m(self, pos_ne_m: np.ndarray) -> float:
        """A lower bound of the distance from a position inside to every edge (cheap where it
        can be: the envelope asks it every tick to skip the edges far from the fence)."""
        return float(np.min(self.edges(pos_ne_m).distance_m))

    def distance_outside(self, pos_ne_m: np.ndarray) -> float:
        """How far outside the fence the position is (0 inside)."""
        return 0.0 if self.inside(pos_ne_m) else float(np.min(self.edges(pos_ne_m).distance_m))

    def boundary(self, pos_ne_m: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """(signed distance, outward unit normal at the nearest point: the way out) per edge;
        positive inside, negative outside."""
        e = self.edges(pos_ne_m)
        sign = 1.0 if self.inside(pos_ne_m) else -1.0
        # on an edge, `towards` is already its outward normal, whichever side inside() puts it
        return [(sign * float(d), n if d <= 1e-9 else sign * n) for d, n in zip(e.distance_m, e.towards)]

    def _set_edges(self, v: np.ndarray) -> None:
        starts, ends = v, np.roll(v, -1, axis=0)
        spans = ends - starts
        span_sq = np.maximum((spans ** 2).sum(-1), 1e-12)
        # sign of the shoelace area in (north, east): +1 when the right-hand normal of each edge
        # points out of the polygon
        area2 = float(np.sum(v[:, 0] * ends[:, 1] - ends[:, 0] * v[:, 1]))
        if abs(area2) < 1e-12:
            raise ValueError("a polygon fence needs a non-zero area; its vertices are collinear")
        winding = 1.0 if area2 > 0 else -1.0
        outward = winding * np.stack([spans[:, 1], -spans[:, 0]], axis=-1) / np.sqrt(span_sq)[:, None]
        for name, value in (("_starts", starts), ("_spans", spans), ("_span_sq", span_sq), ("_outward", outward),
                            ("_path", PolygonPath(v))):
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class CircleFence(Geofence):
    centre_ne_m: tuple[float, float]
    radius_m: float

    def __post_init__(self):
        if not self.radius_m > 0:
            raise ValueError(f"a circle fence needs a radius > 0, got {self.radius_m!r}")
        k = np.arange(CIRCLE_EDGES) * 2 * np.pi / CIRCLE_EDGES
        r = self.radius_m / np.cos(np.pi / CIRCLE_EDGES)  # circumscribed: the circle touches each edge
        object.__setattr__(self, "_corners", np.asarray(self.centre_ne_m, dtype=float) +
                           r * np.stack([np.cos(k), np.sin(k)], axis=-1))
        self._set_edges(self._corners)

    def inside(self, pos_ne_m):
        return float(np.linalg.norm(np.asarray(pos_ne_m, dtype=float)[:2] - self.centre_ne_m)) <= self.radius_m

    def clearance_m(self, pos_ne_m):
        # to the circle: its circumscribed edges lie outside it, so no nearer than this
        return self.radius_m - float(np.linalg.norm(np.asarray(pos_ne_m, dtype=float)[:2] - self.centre_ne_m))

    def vertices(self):
        return self._corners.copy()


@dataclass(frozen=True)
class PolygonFence(Geofence):
    vertices_ne_m: tuple[tuple[float, float], ...]
    _path: PolygonPath = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if len(self.vertices_ne_m) < 3:
            raise ValueError(f"a polygon fence needs at least 3 vertices, got {len(self.vertices_ne_m)}")
        v = np.asarray(self.vertices_ne_m, dtype=float)
        if not np.all(np.isfinite(v)):
            raise ValueError("a polygon fence's vertices must be finite numbers")
        crossing = _first_crossing(v)
        if crossing is not None:  # inside or outside would be ambiguous, and so would each edge's side
            i, j = crossing
            raise ValueError(f"a polygon fence must not cross itself: edge {i} ({v[i].tolist()} -> "
                             f"{v[(i + 1) % len(v)].tolist()}) meets edge {j} ({v[j].tolist()} -> "
                             f"{v[(j + 1) % len(v)].tolist()})")
        self._set_edges(v)

    def inside(self, pos_ne_m):
        return bool(self._path.contains_point(tuple(np.asarray(pos_ne_m, dtype=float)[:2])))

    def vertices(self):
        return np.asarray(self.vertices_ne_m, dtype=float)


def _first_crossing(v: np.ndarray) -> tuple[int, int] | None:
    """The first two edges of a closed polygon that touch or cross, other than neighbours at
    their shared vertex (a repeated vertex counts), or None."""
    n = len(v)
    a, b = v, np.roll(v, -1, axis=0)

    def orient(p, q, r):
        return np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    def on(p, q, r):  # r on segment pq, given collinear
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    for i in range(n):
        if np.allclose(a[i], b[i]):
            return i, (i + 1) % n
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue  # neighbours share a vertex
            p1, p2, q1, q2 = a[i], b[i], a[j], b[j]
            o1, o2, o3, o4 = orient(p1, p2, q1), orient(p1, p2, q2), orient(q1, q2, p1), orient(q1, q2, p2)
            if (o1 != o2 and o3 != o4) or (o1 == 0 and on(p1, p2, q1)) or (o2 == 0 and on(p1, p2, q2)) \
                    or (o3 == 0 and on(q1, q2, p1)) or (o4 == 0 and on(q1, q2, p2)):
                return i, j
    return None

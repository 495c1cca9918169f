"""Walls: the site map's line segments in the shared NE plane (metres), [n0, e0, n1, e1] each,
that no vehicle may fly through; the distance and direction from a position to each, as the
safety envelope's fence layer steers on (a fence's edge and a wall obey one law,
core/geofence.py's nearest point of a segment), and whether a straight move crosses one. The
batched forms (crossings, distance_to_walls: moves (E, P, 2), walls (E, K, 4)) are the
simulator's too (fields/walls.py)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gasswarm.core.geofence import EdgeDistances, nearest_on_segments

MIN_WALL_LENGTH_M = 0.01


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def crossings(start: np.ndarray, end: np.ndarray, walls: np.ndarray, slack: float = 0.0) -> np.ndarray:
    """(E, P, K) bool: the move start -> end (E, P, 2) crosses wall k (its length stretched by
    `slack`, a fraction, at both ends)."""
    a, b = walls[:, None, :, :2], walls[:, None, :, 2:]  # (E, 1, K, 2)
    p, q = start[:, :, None, :], end[:, :, None, :]  # (E, P, 1, 2)
    r, s = q - p, b - a
    den = _cross(r, s)
    ok = np.abs(den) > 1e-12  # parallel moves never cross
    safe = np.where(ok, den, 1.0)
    t, u = _cross(a - p, s) / safe, _cross(a - p, r) / safe
    return ok & (t >= 0) & (t <= 1) & (u >= -slack) & (u <= 1 + slack)


def distance_to_walls(points: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """(E, P, K) distance (m) from points (E, P, 2) to each wall segment."""
    a, s = walls[:, None, :, :2], walls[:, None, :, 2:] - walls[:, None, :, :2]
    rel = points[:, :, None, :] - a
    along = np.clip((rel * s).sum(-1) / np.maximum((s * s).sum(-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(rel - along[..., None] * s, axis=-1)


@dataclass(frozen=True)
class Walls:
    segments_ne_m: tuple[tuple[float, float, float, float], ...]
    _rows: np.ndarray = field(init=False, repr=False, compare=False)
    _starts: np.ndarray = field(init=False, repr=False, compare=False)
    _spans: np.ndarray = field(init=False, repr=False, compare=False)
    _span_sq: np.ndarray = field(init=False, repr=False, compare=False)
    _normals: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        seg = np.asarray(self.segments_ne_m, dtype=float).reshape(-1, 4)
        # tuples of floats, whatever was given: hashable and compared by value (a list or an
        # array made the limits that hold these unhashable, and == ambiguous)
        object.__setattr__(self, "segments_ne_m", tuple(tuple(float(x) for x in row) for row in seg))
        for k, row in enumerate(seg):
            if not np.all(np.isfinite(row)):
                raise ValueError(f"wall {k} {row.tolist()}: every coordinate must be a finite number of metres")
            if float(np.hypot(row[2] - row[0], row[3] - row[1])) < MIN_WALL_LENGTH_M:
                raise ValueError(f"wall {k} {row.tolist()}: its ends must be at least {MIN_WALL_LENGTH_M} m apart")
        spans = seg[:, 2:] - seg[:, :2]
        span_sq = (spans ** 2).sum(-1)
        # on the wall itself no side is nearer: its left-hand normal, one way for every caller
        normals = np.stack([-spans[:, 1], spans[:, 0]], axis=-1) / np.sqrt(np.maximum(span_sq, 1e-24))[:, None]
        for name, value in (("_rows", seg), ("_starts", seg[:, :2]), ("_spans", spans), ("_span_sq", span_sq), ("_normals", normals)):
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self._starts)

    def normal(self, k: int) -> np.ndarray:
        """Wall k's unit left-hand normal (NE), the side a position is on by the sign of (p - its
        first end) . normal."""
        return self._normals[k].copy()

    def as_array(self) -> np.ndarray:
        """(K, 4) [n0, e0, n1, e1] rows, as the simulator's fields take them (fields/walls.py)."""
        return self._rows.copy()

    def edges(self, pos_ne_m) -> EdgeDistances:
        """Distance and direction from a position to the nearest point of every wall."""
        return nearest_on_segments(pos_ne_m, self._starts, self._spans, self._span_sq, self._normals)

    def clearance_m(self, pos_ne_m) -> float:
        """The distance to the nearest wall (inf with none)."""
        return float(np.min(self.edges(pos_ne_m).distance_m)) if len(self) else float("inf")

    def distance_to_move_m(self, start_ne_m, end_ne_m) -> float:
        """How near the straight move start -> end comes to a wall (0: it touches or crosses one;
        inf with none)."""
        if not len(self):
            return float("inf")
        if self.crossed(start_ne_m, end_ne_m):
            return 0.0
        move = np.concatenate([np.asarray(start_ne_m, dtype=float)[:2], np.asarray(end_ne_m, dtype=float)[:2]])
        ends = distance_to_walls(move.reshape(1, 2, 2), self._rows[None])  # the move's ends to the walls
        corners = distance_to_walls(self._rows.reshape(1, -1, 2), move.reshape(1, 1, 4))  # the walls' ends to it
        return float(min(ends.min(), corners.min()))

    def crossed(self, start_ne_m, end_ne_m) -> bool:
        """Whether the straight move start -> end touches or crosses a wall: crossings() (a move
        parallel to a wall never crosses it there), and a move along a wall's own line through it."""
        if not len(self):
            return False
        p = np.asarray(start_ne_m, dtype=float)[:2]
        r = np.asarray(end_ne_m, dtype=float)[:2] - p
        if float(r @ r) < 1e-24:  # no move: on a wall or not
            return self.clearance_m(p) < 1e-12
        if crossings(p[None, None], (p + r)[None, None], self._rows[None]).any():
            return True
        # parallel and on the wall's line: the move's and the wall's stretches of it overlap
        a, s = self._starts, self._spans
        q = a - p
        inline = (np.abs(_cross(r, s)) <= 1e-12) & (np.abs(_cross(q, r)) <= 1e-12)
        if not inline.any():
            return False
        rr = float(r @ r)
        t0, t1 = (q @ r) / rr, ((q + s) @ r) / rr  # the wall's ends along the move (0..1: on it)
        lo, hi = np.minimum(t0, t1), np.maximum(t0, t1)
        return bool(np.any(inline & (hi >= 0) & (lo <= 1)))

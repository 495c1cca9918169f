"""Walls: the site map's line segments in the shared NE plane (metres), [n0, e0, n1, e1] each,
that no vehicle may fly through; the distance and direction from a position to each, as the
safety envelope's fence layer steers on (a fence's edge and a wall obey one law,
core/geofence.py's nearest point of a segment), and whether a straight move crosses one."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gasswarm.core.geofence import EdgeDistances, nearest_on_segments

MIN_WALL_LENGTH_M = 0.01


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

    def as_array(self) -> np.ndarray:
        """(K, 4) [n0, e0, n1, e1] rows, as the simulator's fields take them (fields/walls.py)."""
        return self._rows.copy()

    def edges(self, pos_ne_m) -> EdgeDistances:
        """Distance and direction from a position to the nearest point of every wall."""
        return nearest_on_segments(pos_ne_m, self._starts, self._spans, self._span_sq, self._normals)

    def clearance_m(self, pos_ne_m) -> float:
        """The distance to the nearest wall (inf with none)."""
        return float(np.min(self.edges(pos_ne_m).distance_m)) if len(self) else float("inf")

    def crossed(self, start_ne_m, end_ne_m) -> bool:
        """Whether the straight move start -> end touches or crosses a wall."""
        if not len(self):
            return False
        p = np.asarray(start_ne_m, dtype=float)[:2]
        r = np.asarray(end_ne_m, dtype=float)[:2] - p
        if float(r @ r) < 1e-24:  # no move: on a wall or not
            return self.clearance_m(p) < 1e-12
        a, s = self._starts, self._spans
        den = r[0] * s[:, 1] - r[1] * s[:, 0]
        ok = np.abs(den) > 1e-12
        safe = np.where(ok, den, 1.0)
        q = a - p
        t = (q[:, 0] * s[:, 1] - q[:, 1] * s[:, 0]) / safe
        u = (q[:, 0] * r[1] - q[:, 1] * r[0]) / safe
        if np.any(ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)):
            return True
        # parallel and on the wall's line: the move's and the wall's stretches of it overlap
        inline = ~ok & (np.abs(q[:, 0] * r[1] - q[:, 1] * r[0]) <= 1e-12)
        if not inline.any():
            return False
        rr = float(r @ r)
        t0, t1 = (q @ r) / rr, ((q + s) @ r) / rr  # the wall's ends along the move (0..1: on it)
        lo, hi = np.minimum(t0, t1), np.maximum(t0, t1)
        return bool(np.any(inline & (hi >= 0) & (lo <= 1)))

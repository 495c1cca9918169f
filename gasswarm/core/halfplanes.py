"""The closest point to a wanted 2-D velocity that keeps every linear constraint n_k . h <= c_k at
once: the safety envelope's fence layer (one constraint per fence edge).

Capping the edges one after another is not that: at a corner under 90 degrees the second cap
undoes the first (a vehicle flown into a 30-degree corner left the fence by 2-3 m). In 2-D
the exact answer is one of a few candidates: the wanted point itself, its projection on one
constraint's line, or the crossing of two lines; the feasible candidate nearest the wanted one
is the solution (a convex quadratic programme has its optimum on at most two active
constraints in the plane). With a speed bound |h| <= max_norm as well, the circle is one more
constraint: the wanted point pulled onto it, and where each line crosses it, join the candidates
(a polygon inside the circle instead made a sharp corner's only way out, at 98 % of the top
speed, look like none)."""

from __future__ import annotations

import numpy as np

TOLERANCE = 1e-9


def closest_in_halfplanes(wanted: np.ndarray, normals: np.ndarray, caps: np.ndarray,
                          max_norm: float | None = None) -> tuple[np.ndarray, bool]:
    """(h, feasible): the h nearest `wanted` with normals @ h <= caps (normals: (k, 2), unit;
    caps: (k,)) and, given max_norm, |h| <= max_norm. When no h keeps them all (contradictory
    constraints), the candidate that breaks the worst of them least, and False."""
    w = np.asarray(wanted, dtype=float)
    n = np.asarray(normals, dtype=float).reshape(-1, 2)
    c = np.asarray(caps, dtype=float).reshape(-1)
    r = np.inf if max_norm is None else float(max_norm)

    def worst(pts: np.ndarray) -> np.ndarray:  # how far each point breaks its worst constraint
        out = np.max(pts @ n.T - c, axis=1) if len(c) else np.full(len(pts), -np.inf)
        return np.maximum(out, np.hypot(pts[:, 0], pts[:, 1]) - r)

    if worst(w[None, :])[0] <= TOLERANCE:
        return w.copy(), True
    over = n @ w - c
    if len(c) and over.max() > TOLERANCE:  # one line broken: its projection, if that keeps the rest, is the answer
        k = int(np.argmax(over))  # (every feasible point is at least the largest `over` away)
        h = w - over[k] * n[k]
        if worst(h[None, :])[0] <= TOLERANCE:
            return h, True
    candidates = [w[None, :], np.zeros((1, 2)), w - over[:, None] * n]  # and onto each line
    if len(c) > 1:  # the crossings of every pair of lines
        i, j = np.triu_indices(len(c), 1)
        det = n[i, 0] * n[j, 1] - n[j, 0] * n[i, 1]
        ok = np.abs(det) > 1e-12
        i, j, det = i[ok], j[ok], det[ok]
        if len(det):
            hx = (n[j, 1] * c[i] - n[i, 1] * c[j]) / det
            hy = (n[i, 0] * c[j] - n[j, 0] * c[i]) / det
            candidates.append(np.stack([hx, hy], axis=-1))
    if np.isfinite(r):
        size = float(np.hypot(*w))
        candidates.append((w * (r / size) if size > 0 else np.array([r, 0.0]))[None, :])
        # each line n . h = c meets the circle at c n +- sqrt(r^2 - c^2) t, t along the line
        cross = np.abs(c) <= r + TOLERANCE  # a line just touching the circle touches it
        foot = c[cross, None] * n[cross]
        along = np.sqrt(np.maximum(r * r - c[cross] ** 2, 0.0))[:, None] * np.stack([-n[cross, 1], n[cross, 0]], axis=-1)
        candidates += [foot + along, foot - along]
    pts = np.concatenate(candidates)
    breaks = worst(pts)
    feasible = breaks <= TOLERANCE
    if feasible.any():
        pts = pts[feasible]
        return pts[np.argmin(np.sum((pts - w) ** 2, axis=1))].copy(), True
    return pts[np.argmin(breaks)].copy(), False

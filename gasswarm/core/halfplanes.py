"""The closest point to a wanted 2-D velocity that keeps every linear constraint n_k . h <= c_k at
once: the safety envelope's fence layer (one constraint per fence edge).

Capping the edges one after another is not that: at a corner under 90 degrees the second cap
undoes the first (a vehicle flown into a 30-degree corner left the fence by 2-3 m). In 2-D
the exact answer is one of a few candidates: the wanted point itself, its projection on one
constraint's line, or the crossing of two lines; the feasible candidate nearest the wanted one
is the solution (a convex quadratic programme has its optimum on at most two active
constraints in the plane)."""

from __future__ import annotations

import numpy as np

TOLERANCE = 1e-9


def closest_in_halfplanes(wanted: np.ndarray, normals: np.ndarray, caps: np.ndarray) -> tuple[np.ndarray, bool]:
    """(h, feasible): the h nearest `wanted` with normals @ h <= caps (normals: (k, 2), unit;
    caps: (k,)). When no h keeps them all (contradictory constraints), the candidate that
    breaks the worst of them least, and False."""
    w = np.asarray(wanted, dtype=float)
    n = np.asarray(normals, dtype=float).reshape(-1, 2)
    c = np.asarray(caps, dtype=float).reshape(-1)
    over = n @ w - c
    if not len(c) or over.max() <= TOLERANCE:
        return w.copy(), True
    # one constraint active: its projection, if that keeps the rest, is the answer (every
    # feasible point is at least the largest `over` away, and this one is exactly that)
    k = int(np.argmax(over))
    h = w - over[k] * n[k]
    if np.all(n @ h <= c + TOLERANCE):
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
    pts = np.concatenate(candidates)
    worst = np.max(pts @ n.T - c, axis=1)
    feasible = worst <= TOLERANCE
    if feasible.any():
        pts = pts[feasible]
        return pts[np.argmin(np.sum((pts - w) ** 2, axis=1))].copy(), True
    return pts[np.argmin(worst)].copy(), False

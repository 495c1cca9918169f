"""How straight a robot went: one definition for the batch simulator, the RL world and the
live flights' score."""

from __future__ import annotations

import numpy as np

# SniffySquad's (arXiv 2411.06121) success: a robot within this distance of the source
ARRIVAL_RADIUS_M = 0.5


def path_efficiency(start_distance_m, final_distance_m, path_length_m) -> np.ndarray:
    """Distance gained towards the source / path flown, elementwise (1: straight at it; 0 for
    a robot that did not move or got no closer)."""
    gained = np.clip(np.asarray(start_distance_m, dtype=float) - final_distance_m, 0.0, None)
    path = np.asarray(path_length_m, dtype=float)
    return np.where(path > 0, gained / np.maximum(path, 1e-12), 0.0)


def arrival_efficiency(shortest_m, path_m, radius_m: float = ARRIVAL_RADIUS_M) -> np.ndarray:
    """SniffySquad's path efficiency of a robot that came within `radius_m` of the source:
    (its shortest way there - radius_m) / the path it flew until then, in [0, 1], elementwise;
    NaN where it had no way there (shortest_m inf)."""
    shortest = np.clip(np.asarray(shortest_m, dtype=float) - radius_m, 0.0, None)
    path = np.asarray(path_m, dtype=float)
    return np.where(np.isfinite(shortest), np.clip(shortest / np.maximum(path, 1e-9), 0.0, 1.0), np.nan)


def first_arrival(track_ne_m, source_ne_m, radius_m: float = ARRIVAL_RADIUS_M) -> tuple[int, float] | None:
    """Where a track (T, 2) first comes within radius_m of the source: (its index, the path
    flown until then, m); None if it never does."""
    track = np.asarray(track_ne_m, dtype=float).reshape(-1, 2)
    inside = np.flatnonzero(np.linalg.norm(track - np.asarray(source_ne_m, dtype=float)[:2], axis=-1) <= radius_m)
    if not len(inside):
        return None
    k = int(inside[0])
    return k, float(np.linalg.norm(np.diff(track[:k + 1], axis=0), axis=-1).sum())

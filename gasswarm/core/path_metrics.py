"""How straight a robot went: one definition for the batch simulator and the RL world."""

from __future__ import annotations

import numpy as np


def path_efficiency(start_distance_m, final_distance_m, path_length_m) -> np.ndarray:
    """Distance gained towards the source / path flown, elementwise (1: straight at it; 0 for
    a robot that did not move or got no closer)."""
    gained = np.clip(np.asarray(start_distance_m, dtype=float) - final_distance_m, 0.0, None)
    path = np.asarray(path_length_m, dtype=float)
    return np.where(path > 0, gained / np.maximum(path, 1e-12), 0.0)

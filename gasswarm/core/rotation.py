"""Headings and yaw rotations in the north-east plane: one definition for every layer.

Angles are counter-clockwise from north towards east in the (north, east) axes, so an angle is
also a bearing, and yaw rotates the body frame's (forward, right) into (north, east).
"""

from __future__ import annotations

import numpy as np


def unit_vectors(angles_rad) -> np.ndarray:
    """(north, east) unit vectors at these angles: shape (..., 2)."""
    a = np.asarray(angles_rad, dtype=float)
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def ring_directions(count: int, phase_rad: float = 0.0) -> np.ndarray:
    """`count` unit vectors dividing the circle equally, the first at `phase_rad`: (count, 2).
    The paper's uniform sensor ring (times its radius) and its N_A action directions (Eq. 3)."""
    return unit_vectors(phase_rad + 2.0 * np.pi * np.arange(count) / count)


def yaw_matrix(yaw_rad: float) -> np.ndarray:
    """The 2x2 rotation from body (forward, right) to (north, east) axes at this yaw."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])


def body_to_ne(vectors_body, yaw_rad: float) -> np.ndarray:
    """Body-frame vectors (..., 2) in north-east axes."""
    return np.asarray(vectors_body, dtype=float) @ yaw_matrix(yaw_rad).T

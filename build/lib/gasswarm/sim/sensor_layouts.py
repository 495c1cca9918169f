"""Sensor layouts for the batch simulator: where each robot's sensors sit on its circular frame."""

from __future__ import annotations

import numpy as np


def uniform_layout(count: int, radius_m: float) -> np.ndarray:
    """The paper's standard model: `count` sensors dividing the frame circle equally, (N, 2)."""
    angles = 2.0 * np.pi * np.arange(count) / count
    return radius_m * np.stack([np.cos(angles), np.sin(angles)], axis=-1)


def random_layout(shape: tuple[int, ...], count: int, radius_m: float, rng: np.random.Generator) -> np.ndarray:
    """Sensors at random angles on the frame circle, independently per robot: shape + (N, 2).

    The paper's 'random formation' (Sect. 4.2.2): the basis no longer sums to zero, which the
    vector-sum method cannot use but a learned or estimating controller can.
    """
    angles = rng.uniform(0.0, 2.0 * np.pi, size=(*shape, count))
    return radius_m * np.stack([np.cos(angles), np.sin(angles)], axis=-1)

"""Sensor layouts for the batch simulator: where each robot's sensors sit on its circular frame."""

from __future__ import annotations

import numpy as np

from gasswarm.core.rotation import ring_directions, unit_vectors


def uniform_layout(count: int, radius_m: float) -> np.ndarray:
    """The paper's standard model: `count` sensors dividing the frame circle equally, (N, 2)."""
    return radius_m * ring_directions(count)


def random_layout(shape: tuple[int, ...], count: int, radius_m: float, rng: np.random.Generator) -> np.ndarray:
    """Sensors at random angles on the frame circle, independently per robot: shape + (N, 2).

    The paper's 'random formation' (Sect. 4.2.2): the basis no longer sums to zero, which the
    vector-sum method cannot use but a learned or estimating controller can.
    """
    return radius_m * unit_vectors(rng.uniform(0.0, 2.0 * np.pi, size=(*shape, count)))

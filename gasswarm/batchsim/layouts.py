"""Random sensor layouts for the batch simulator: a new draw of the paper's random formation for
every robot at once. One layout is a SensorGeometry (core/sensor_frame.py: a ring, or sensors at
given angles); this draws many."""

from __future__ import annotations

import numpy as np

from gasswarm.core.rotation import unit_vectors


def random_layout(shape: tuple[int, ...], count: int, radius_m: float, rng: np.random.Generator) -> np.ndarray:
    """Sensors at random angles on the frame circle, independently per robot: shape + (N, 2).

    The paper's 'random formation' (Sect. 4.2.2): the basis no longer sums to zero, which the
    vector-sum method cannot use but a learned or estimating controller can.
    """
    return radius_m * unit_vectors(rng.uniform(0.0, 2.0 * np.pi, size=(*shape, count)))

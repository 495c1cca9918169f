import numpy as np

from gasswarm.core.path_metrics import path_efficiency


def test_straight_at_the_source_is_one_and_a_detour_less():
    eff = path_efficiency([10.0, 10.0, 10.0, 10.0], [0.0, 0.0, 12.0, 10.0], [10.0, 20.0, 5.0, 0.0])
    np.testing.assert_allclose(eff, [1.0, 0.5, 0.0, 0.0])  # straight, a detour, farther away, never moved

import numpy as np

from gasswarm.core.path_metrics import path_efficiency


def test_straight_at_the_source_is_one_and_a_detour_less():
    eff = path_efficiency([10.0, 10.0, 10.0, 10.0], [0.0, 0.0, 12.0, 10.0], [10.0, 20.0, 5.0, 0.0])
    np.testing.assert_allclose(eff, [1.0, 0.5, 0.0, 0.0])  # straight, a detour, farther away, never moved


def test_arrival_efficiency_counts_to_the_radius_and_has_none_without_a_way():
    from gasswarm.core.path_metrics import arrival_efficiency

    eff = arrival_efficiency([10.5, 10.5, 0.2, np.inf], [10.0, 20.0, 3.0, 5.0], 0.5)
    np.testing.assert_allclose(eff, [1.0, 0.5, 0.0, np.nan])  # straight, a detour, started inside, no way


def test_first_arrival_is_the_first_point_within_the_radius_and_the_path_to_it():
    from gasswarm.core.path_metrics import first_arrival

    track = [[10.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.3, 0.0], [0.0, 0.0]]
    k, path = first_arrival(track, [0.0, 0.0], 0.5)
    assert k == 3
    assert path == 6.0 + 3.0 + np.hypot(3.7, 3.0)
    assert first_arrival(track[:3], [0.0, 0.0], 0.5) is None
    assert first_arrival([[0.1, 0.0]], [0.0, 0.0]) == (0, 0.0)  # started there

"""The site map's walls: distances, directions and crossings, checked against the simulator's own
segment geometry (fields/walls.py) for any segments."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gasswarm.core.walls import Walls
from gasswarm.fields.walls import crossings, distance_to_walls

coord = st.floats(-50.0, 50.0)
segment = st.tuples(coord, coord, coord, coord).filter(lambda w: np.hypot(w[2] - w[0], w[3] - w[1]) > 0.1)


def test_distance_and_direction_to_the_nearest_point_of_each_wall():
    walls = Walls(((0.0, 0.0, 0.0, 10.0), (5.0, -5.0, 5.0, 5.0)))
    e = walls.edges((3.0, 12.0))
    np.testing.assert_allclose(e.distance_m, [np.hypot(3.0, 2.0), np.hypot(2.0, 7.0)])
    np.testing.assert_allclose(e.nearest_ne_m, [[0.0, 10.0], [5.0, 5.0]])
    np.testing.assert_allclose(e.towards[0], np.array([-3.0, -2.0]) / np.hypot(3.0, 2.0))
    assert walls.clearance_m((3.0, 12.0)) == pytest.approx(np.hypot(3.0, 2.0))
    assert Walls(()).clearance_m((0.0, 0.0)) == np.inf


@pytest.mark.parametrize("row,why", [((0.0, 0.0, float("nan"), 1.0), "finite"), ((1.0, 1.0, 1.0, 1.0), "apart")])
def test_a_wall_that_is_no_segment_is_refused_by_its_index(row, why):
    with pytest.raises(ValueError, match=f"wall 1 .*{why}"):
        Walls(((0.0, 0.0, 0.0, 5.0), row))


def test_a_move_along_the_wall_s_own_line_through_it_is_a_crossing():
    walls = Walls(((0.0, 0.0, 0.0, 10.0),))
    assert walls.crossed((0.0, -5.0), (0.0, 1.0))
    assert not walls.crossed((0.0, -5.0), (0.0, -1.0))
    assert walls.crossed((-1.0, 5.0), (1.0, 5.0)) and not walls.crossed((-1.0, 5.0), (-0.5, 5.0))


@settings(max_examples=300, deadline=None)
@given(st.lists(segment, min_size=1, max_size=6), st.tuples(coord, coord), st.tuples(coord, coord))
def test_distances_and_crossings_agree_with_the_simulator_s_geometry(segments, a, b):
    walls = Walls(tuple(segments))
    arr = np.array(segments, dtype=float)[None]
    np.testing.assert_allclose(walls.edges(a).distance_m, distance_to_walls(np.array([[a]], dtype=float), arr)[0, 0],
                               atol=1e-9)
    sim = bool(crossings(np.array([[a]], dtype=float), np.array([[b]], dtype=float), arr).any())
    if sim:  # the simulator's test is the strict one: every crossing it finds is one here
        assert walls.crossed(a, b)
    np.testing.assert_allclose(walls.as_array(), arr[0])


def test_standing_still_crosses_nothing_unless_it_stands_on_a_wall():
    walls = Walls(((0.0, -1.0, 0.0, 1.0),))
    assert not walls.crossed((5.0, 0.0), (5.0, 0.0))
    assert walls.crossed((0.0, 0.5), (0.0, 0.5))

"""The site map's walls: distances, directions and crossings, checked for any segments against
geometry done another way (dense sampling, the textbook orientation test)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gasswarm.core.walls import Walls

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


def segments_meet(p1, p2, q1, q2) -> bool:
    """The textbook orientation test (closed segments, collinear overlaps included): the oracle."""
    def orient(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0 if abs(v) < 1e-9 else (1 if v > 0 else -1)

    def on(a, b, c):  # c on segment ab, given collinear
        return min(a[0], b[0]) - 1e-9 <= c[0] <= max(a[0], b[0]) + 1e-9 and \
            min(a[1], b[1]) - 1e-9 <= c[1] <= max(a[1], b[1]) + 1e-9

    o1, o2, o3, o4 = orient(p1, p2, q1), orient(p1, p2, q2), orient(q1, q2, p1), orient(q1, q2, p2)
    if o1 != o2 and o3 != o4:
        return True
    return any(o == 0 and on(a, b, c) for o, a, b, c in ((o1, p1, p2, q1), (o2, p1, p2, q2), (o3, q1, q2, p1),
                                                         (o4, q1, q2, p2)))


@settings(max_examples=300, deadline=None)
@given(st.lists(segment, min_size=1, max_size=6), st.tuples(coord, coord), st.tuples(coord, coord))
def test_distances_and_crossings_agree_with_independent_geometry(segments, a, b):
    walls = Walls(tuple(segments))
    arr = np.array(segments, dtype=float)
    # distance: against a dense sampling of each wall
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    for k, w in enumerate(arr):
        pts = w[:2] + t * (w[2:] - w[:2])
        assert walls.edges(a).distance_m[k] == pytest.approx(np.min(np.hypot(*(pts - a).T)), abs=0.05)
    # a crossing: the orientation test, away from its knife edges (a move that only grazes a
    # wall's end or line within 1e-6 m can go either way in floating point)
    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    near_edge = any(abs(cross(np.subtract(b, a), np.subtract(q, a))) < 1e-6 * np.hypot(*np.subtract(b, a)) or
                    abs(cross(w[2:] - w[:2], np.subtract(p, w[:2]))) < 1e-6 * np.hypot(*(w[2:] - w[:2]))
                    for w in arr for q in (w[:2], w[2:]) for p in (a, b))
    if not near_edge:
        assert walls.crossed(a, b) == any(segments_meet(a, b, w[:2], w[2:]) for w in arr)
    np.testing.assert_allclose(walls.as_array(), arr)


def test_standing_still_crosses_nothing_unless_it_stands_on_a_wall():
    walls = Walls(((0.0, -1.0, 0.0, 1.0),))
    assert not walls.crossed((5.0, 0.0), (5.0, 0.0))
    assert walls.crossed((0.0, 0.5), (0.0, 0.5))

"""The shortest way round walls (fields/walls.py): what the turbulent experiment's path
efficiency divides by."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gasswarm.fields.walls import shortest_path_m, visible

ROOM = (-10.0, 10.0, 0.0, 40.0)
WALL = np.array([[[-10.0, 15.0, 2.0, 15.0]]])  # from the room's south edge to 2 m north of its centre line


def test_the_straight_line_where_nothing_is_in_the_way_else_round_the_free_end():
    start, goal = np.array([[[0.0, 30.0], [5.0, 30.0]]]), np.array([[0.0, 0.0]])
    got = shortest_path_m(start, goal, WALL, 0.3, ROOM)[0]
    # (0, 30): behind the wall, round its end 0.3 m past it at (2.3, 15); (5, 30): passes it
    assert got[0] == pytest.approx(2 * np.hypot(2.3, 15.0))
    assert got[1] == pytest.approx(np.hypot(5.0, 30.0))


def test_an_end_at_the_room_s_edge_is_closed_and_a_wall_across_the_room_leaves_no_way():
    start, goal = np.array([[[-5.0, 30.0]]]), np.array([[-5.0, 0.0]])
    # the south end touches the room's edge: the way is round the north end, not past the edge
    assert shortest_path_m(start, goal, WALL, 0.3, ROOM)[0, 0] == pytest.approx(2 * np.hypot(7.3, 15.0))
    across = np.array([[[-10.0, 15.0, 10.0, 15.0]]])
    assert shortest_path_m(start, goal, across, 0.3, ROOM)[0, 0] == np.inf


def test_a_chicane_is_flown_through_both_gaps():
    chicane = np.array([[[-10.0, 15.0, 2.0, 15.0], [-2.0, 25.0, 10.0, 25.0]]])
    start, goal = np.array([[[0.0, 35.0]]]), np.array([[0.0, 5.0]])
    a, b = (-2.3, 25.0), (2.3, 15.0)  # round the north wall's south end, then the south wall's north end
    want = np.hypot(0 - a[0], 35 - a[1]) + np.hypot(a[0] - b[0], a[1] - b[1]) + np.hypot(b[0], b[1] - 5.0)
    assert shortest_path_m(start, goal, chicane, 0.3, ROOM)[0, 0] == pytest.approx(want)
    assert not visible(start, goal[:, None], chicane)[0, 0, 0]


points = st.tuples(st.floats(-9.5, 9.5), st.floats(0.5, 39.5))


@settings(max_examples=100, deadline=None)
@given(points, points, st.floats(-8.0, 8.0), st.floats(5.0, 35.0))
def test_never_shorter_than_the_straight_line_and_equal_to_it_without_walls(p, q, tip_n, wall_e):
    start, goal = np.array([[p]]), np.array([q])
    straight = float(np.hypot(p[0] - q[0], p[1] - q[1]))
    assert shortest_path_m(start, goal, np.zeros((1, 0, 4)), 0.3, ROOM)[0, 0] == pytest.approx(straight)
    wall = np.array([[[-10.0, wall_e, tip_n, wall_e]]])
    assert shortest_path_m(start, goal, wall, 0.3, ROOM)[0, 0] >= straight - 1e-9

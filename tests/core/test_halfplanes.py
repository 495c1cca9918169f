"""closest_in_halfplanes: the nearest point keeping every half-plane (and a speed bound), exact,
checked against a dense search of the disc."""

import numpy as np
from hypothesis import given, settings, strategies as st

from gasswarm.core.halfplanes import TOLERANCE, closest_in_halfplanes

R = 4.0
# every point of the disc of radius R on a polar grid: a brute-force answer to compare with
_rho, _phi = np.meshgrid(np.linspace(0.0, R, 161), np.linspace(0.0, 2 * np.pi, 721))
GRID = np.stack([(_rho * np.cos(_phi)).ravel(), (_rho * np.sin(_phi)).ravel()], axis=-1)


def unit(angles):
    return np.stack([np.cos(angles), np.sin(angles)], axis=-1)


def test_a_sharp_corner_s_only_way_out_is_found_near_the_top_speed():
    # at the vertex of a 15-degree wedge, inside both stand-offs: only v_n >= 3.83 m/s along
    # the bisector leaves both, under a top speed of 3.875 (a 16-gon inside the circle found none)
    normals = np.array([[-0.13052619, -0.99144486], [-0.13052619, 0.99144486]])
    h, ok = closest_in_halfplanes(np.zeros(2), normals, np.array([-0.5, -0.5]), max_norm=3.875)
    assert ok and np.all(normals @ h <= -0.5 + 1e-9) and np.hypot(*h) <= 3.875 + 1e-9
    assert abs(h[0] - 0.5 / 0.13052619) < 1e-6 and abs(h[1]) < 1e-9


@settings(max_examples=300, deadline=None)
@given(st.tuples(st.floats(-8, 8), st.floats(-8, 8)),
       st.lists(st.tuples(st.floats(0, 2 * np.pi), st.floats(-3.0, 5.0)), min_size=0, max_size=5),
       st.booleans())
def test_the_answer_is_feasible_and_no_feasible_point_is_nearer(wanted, lines, bounded):
    w = np.array(wanted)
    normals = unit(np.array([a for a, _ in lines])).reshape(-1, 2)
    caps = np.array([c for _, c in lines])
    h, ok = closest_in_halfplanes(w, normals, caps, max_norm=R if bounded else None)
    grid = GRID if bounded else np.concatenate([GRID * 3.0, GRID])  # unbounded: search further too
    keeps = np.all(grid @ normals.T <= caps + 1e-12, axis=1) if len(caps) else np.ones(len(grid), bool)
    if keeps.any():  # some point keeps everything: the answer does, and is the nearest
        assert ok
        assert np.all(normals @ h <= caps + 10 * TOLERANCE)
        if bounded:
            assert np.hypot(*h) <= R + 10 * TOLERANCE
        nearest = np.min(np.hypot(*(grid[keeps] - w).T))
        assert np.hypot(*(h - w)) <= nearest + 1e-9
    elif ok:  # the grid may miss a sliver; what is called feasible must be
        assert np.all(normals @ h <= caps + 10 * TOLERANCE)

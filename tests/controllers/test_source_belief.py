import numpy as np
import pytest

from gasswarm.controllers.source_belief import SourceBelief, WindEstimate

EAST = np.array([0.0, 1.0])  # the wind blows towards +east


def belief():
    b = SourceBelief((-10.0, 10.0, 0.0, 40.0), cell_m=1.0)
    b.reset((1, 1))
    return b


def fold(b, pos, hit, times=1, tan=0.3):
    for _ in range(times):
        b.update(np.array([[pos]], dtype=float), np.array([[hit]]), EAST[None, None], np.array([[tan]]), 0.5)


def test_a_hit_puts_the_source_upwind_in_a_cone_and_a_miss_clears_it():
    b = belief()
    p_hit = b.hit_probability(np.array([0.0, 20.0]), EAST, np.array(0.3))
    grid = p_hit.reshape(b.grid_shape)
    # upwind of the robot on its line: likely; downwind of it, or far across the wind: not
    assert grid[10, 10] > 0.5 and grid[10, 30] < 0.05 and grid[0, 10] < 0.05
    fold(b, [0.0, 20.0], True, times=10)
    mean, _ = b.mean_and_spread()
    assert mean[0, 0, 1] < 20.0 and abs(mean[0, 0, 0]) < 2.0
    before = b.posterior()[0, 0].reshape(b.grid_shape)[10, 5]  # a source at (0.5, 5.5)
    fold(b, [0.0, 10.0], False, times=10)  # nothing 4.5 m downwind of it: less likely there
    assert b.posterior()[0, 0].reshape(b.grid_shape)[10, 5] < before


def test_hits_from_two_places_pin_the_source_down():
    b = belief()
    source = np.array([2.0, 5.0])
    rng = np.random.default_rng(0)
    for _ in range(200):  # robots across the plume read hits and misses from the true cone
        pos = np.array([rng.uniform(-8, 8), rng.uniform(3, 30)])
        p = b.hit_probability(pos, EAST, np.array(0.3))[np.argmin(np.linalg.norm(b.cells_ne_m - source, axis=1))]
        fold(b, pos, rng.random() < p)
    assert np.linalg.norm(b.local_mean()[0, 0] - source) < 1.5


def test_the_local_mean_lies_between_cells():
    b = belief()
    b.log_post[0, 0, :] = -50.0
    i = b.cell_index(np.array([0.2, 5.2]))
    b.log_post[0, 0, i] = 0.0
    b.log_post[0, 0, b.cell_index(np.array([0.2, 6.2]))] = 0.0  # two equal cells side by side
    assert b.local_mean()[0, 0] == pytest.approx([0.5, 6.0], abs=0.05)


def test_bad_bounds_and_probabilities_are_refused():
    with pytest.raises(ValueError, match="bounds_m"):
        SourceBelief((1.0, 0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="p_false"):
        SourceBelief((0.0, 1.0, 0.0, 1.0), p_max=0.01, p_false=0.02)


def test_wind_estimate_gives_direction_and_gustiness():
    w = WindEstimate(window_s=10.0)
    rng = np.random.default_rng(1)
    for _ in range(2000):
        w.update(np.array([[[rng.normal(0, 0.3), 1.0 + rng.normal(0, 0.1)]]]), 0.25)
    assert w.direction()[0, 0] == pytest.approx([0.0, 1.0], abs=0.1)
    assert w.tan_spread()[0, 0] == pytest.approx(0.3, rel=0.3)

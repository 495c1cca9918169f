import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gasswarm.controllers.source_belief import SourceBelief, WindEstimate

EAST = np.array([0.0, 1.0])  # the wind blows towards +east


def belief():
    b = SourceBelief((-10.0, 10.0, 0.0, 40.0), cell_m=1.0)
    b.reset((1, 1))
    return b


def fold(b, pos, hit, times=1, tan=0.3, level=None):
    for _ in range(times):
        b.update(np.array([[pos]], dtype=float), np.array([[hit]]), EAST[None, None], np.array([[tan]]), 0.5,
                 level=None if level is None else np.array([[level]], dtype=float))


def along_the_axis(b, source_ne_m, strength, tan=0.3, flat=False):
    """Hits on the wind's axis 3-20 m downwind of the source, each at the puff plume's median
    level there (strength / (x + 1 m)), or all at one level (`flat`)."""
    for x in np.linspace(3.0, 20.0, 35):
        fold(b, [source_ne_m[0], source_ne_m[1] + x], True, tan=tan,
             level=strength / 4.0 if flat else strength / (x + 1.0))


def test_levels_that_fall_downwind_place_the_source_along_the_wind_where_hits_cannot():
    """Every reading a hit, on the axis: the cone alone puts the source anywhere upwind of the
    first of them; their levels, falling as 1 / distance, put it at the source. (The default
    setting's worst declaration, 10.6 m downwind of the source, was such a place.)"""
    source = np.array([0.5, 5.5])  # a cell's centre
    levels, hits_only = belief(), SourceBelief((-10.0, 10.0, 0.0, 40.0), cell_m=1.0, level_sigma=None)
    hits_only.reset((1, 1))
    along_the_axis(levels, source, 2000.0)
    along_the_axis(hits_only, source, 2000.0)
    assert np.linalg.norm(levels.local_mean()[0, 0] - source) < 1.0
    assert np.linalg.norm(hits_only.local_mean()[0, 0] - source) > 1.5
    flat = belief()  # the same hits at one level: as far upwind as the area goes, not at the source
    along_the_axis(flat, source, 2000.0, flat=True)
    assert flat.local_mean()[0, 0, 1] < 2.0


def test_levels_noisy_about_a_law_not_the_models_do_not_mislead_the_belief():
    """Hits and misses across the cone (by the true source's cone), each hit's level at the
    plume's own law (its 0.3 m length, not the model's 1 m), falling across the wind, spread
    about it by a factor of e as measured: on six seeds the source within 1.2 m each time, and
    nearer on average than by the hits and misses alone (0.65 against 0.81 m here)."""
    source = np.array([0.5, 5.5])
    errors = []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        levels, cone = belief(), SourceBelief((-10.0, 10.0, 0.0, 40.0), cell_m=1.0, level_sigma=None)
        cone.reset((1, 1))
        k = np.argmin(np.linalg.norm(levels.cells_ne_m - source, axis=1))
        for _ in range(300):
            x, y = rng.uniform(1.0, 25.0), rng.uniform(-4.0, 4.0)
            pos = source + [y, x]
            hit = rng.random() < levels.hit_probability(pos, EAST, np.array(0.3))[k]
            w = 0.5 + 0.3 * x  # the cone's width there: the level's crosswind fall
            level = 2000.0 / (x + 0.3) * np.exp(-0.5 * y * y / (w * w) + rng.normal(0.0, 1.0))
            for b in (levels, cone):
                fold(b, pos, hit, level=level)
        errors.append([np.linalg.norm(b.local_mean()[0, 0] - source) for b in (levels, cone)])
    errors = np.array(errors)
    assert errors[:, 0].max() < 1.2 and errors[:, 0].mean() < errors[:, 1].mean()


def test_a_robot_left_out_with_a_nan_position_does_not_poison_its_belief():
    b = belief()
    b.reset((1, 2))
    b.update(np.array([[[0.0, 10.0], [np.nan, 5.0]]]), np.array([[True, True]]), np.broadcast_to(EAST, (1, 2, 2)),
             np.full((1, 2), 0.3), 0.5, use=np.array([[True, False]]), level=np.array([[50.0, 60.0]]))
    assert np.isfinite(b.log_post).all()


@given(st.floats(1e-3, 1e5), st.floats(0.1, 0.6))
@settings(max_examples=30, deadline=None)
def test_the_source_strength_does_not_move_the_posterior(scale, tan):
    """Its scale is left free: the same levels times any factor give the same posterior, and not
    the cone's alone (the levels count)."""
    a, b = belief(), belief()
    along_the_axis(a, (0.5, 5.5), 2000.0, tan=tan)
    along_the_axis(b, (0.5, 5.5), 2000.0 * scale, tan=tan)
    assert np.allclose(a.log_post, b.log_post, atol=1e-6 * max(1.0, np.abs(a.log_post).max()))
    cone = SourceBelief((-10.0, 10.0, 0.0, 40.0), cell_m=1.0, level_sigma=None)
    cone.reset((1, 1))
    along_the_axis(cone, (0.5, 5.5), 2000.0, tan=tan)
    assert not np.allclose(a.log_post, cone.log_post, atol=1e-3)


def test_a_miss_an_unknown_level_or_a_reading_left_out_says_nothing_of_levels():
    b = belief()
    fold(b, [0.0, 10.0], True, level=50.0)
    before = b.log_post.copy()
    fold(b, [0.0, 12.0], False, level=40.0)  # a miss: its level is noise below the threshold
    fold(b, [0.0, 12.0], False, level=None)
    b.update(np.array([[[0.0, 14.0]]]), np.array([[True]]), EAST[None, None], np.array([[0.3]]), 0.5,
             use=np.array([[False]]), level=np.array([[900.0]]))  # left out (a dead array)
    assert not np.allclose(b.log_post, before)  # the misses counted, as misses
    cone_only = SourceBelief((-10.0, 10.0, 0.0, 40.0), cell_m=1.0, level_sigma=None)
    cone_only.reset((1, 1))
    fold(cone_only, [0.0, 10.0], True)
    fold(cone_only, [0.0, 12.0], False, times=2)
    # the level term is the one hit's: no spread, nothing (a second level would have spread)
    assert np.allclose(b.log_post, cone_only.log_post, atol=1e-9)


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
    b._log_hits[0, 0, :] = -50.0  # no level read yet: the posterior is the cone's
    i = b.cell_index(np.array([0.2, 5.2]))
    b._log_hits[0, 0, i] = 0.0
    b._log_hits[0, 0, b.cell_index(np.array([0.2, 6.2]))] = 0.0  # two equal cells side by side
    assert b.local_mean()[0, 0] == pytest.approx([0.5, 6.0], abs=0.05)


def test_bad_bounds_and_probabilities_are_refused():
    with pytest.raises(ValueError, match="bounds_m"):
        SourceBelief((1.0, 0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="p_false"):
        SourceBelief((0.0, 1.0, 0.0, 1.0), p_max=0.01, p_false=0.02)
    for sigma, near in ((0.0, 1.0), (-1.0, 1.0), (1.0, 0.0)):
        with pytest.raises(ValueError, match="level_sigma"):
            SourceBelief((0.0, 1.0, 0.0, 1.0), level_sigma=sigma, level_near_m=near)


def test_wind_estimate_gives_direction_and_gustiness():
    w = WindEstimate(window_s=10.0)
    rng = np.random.default_rng(1)
    for _ in range(2000):
        w.update(np.array([[[rng.normal(0, 0.3), 1.0 + rng.normal(0, 0.1)]]]), 0.25)
    assert w.direction()[0, 0] == pytest.approx([0.0, 1.0], abs=0.1)
    assert w.tan_spread()[0, 0] == pytest.approx(0.3, rel=0.3)

import numpy as np
import pytest

from gasswarm.batchsim.turbulent_world import TurbulentSetting, TurbulentWorld

SMALL = TurbulentSetting(time_limit_s=20.0, warm_up_s=20.0)


def test_a_robot_flown_straight_to_the_source_succeeds_with_efficiency_near_one():
    w = TurbulentWorld(SMALL, 4, np.random.default_rng(0))
    while not w.over:
        to = w.sources[:, None] - w.pos
        w.step(to / np.maximum(np.linalg.norm(to, axis=-1, keepdims=True), 1e-9))
    m = w.metrics()
    # 20 s at 1 m/s does not reach a source 20-30 m away: none succeeds, nothing is made up
    assert not m["success"].any() and np.isnan(m["path_efficiency"]).all()
    w = TurbulentWorld(TurbulentSetting(time_limit_s=60.0, warm_up_s=20.0), 4, np.random.default_rng(0))
    while not w.over:
        to = w.sources[:, None] - w.pos
        w.step(to / np.maximum(np.linalg.norm(to, axis=-1, keepdims=True), 1e-9))
    m = w.metrics()
    assert m["success"].all()
    assert m["path_efficiency"] == pytest.approx(np.ones(4), abs=0.05)
    assert (m["time_s"] > 15.0).all()


def test_observation_has_readings_wind_and_what_the_others_shared_at_the_share_rate():
    w = TurbulentWorld(SMALL, 2, np.random.default_rng(1))
    o = w.observe()
    assert o.values.shape == (2, 3, 4) and o.wind_ne_mps.shape == (2, 3, 2)
    assert o.wind_ne_mps[..., 1].mean() > 0.5  # from the west
    assert o.shared.fresh.all() and o.shared.pos_ne_m.shape == (2, 3, 2, 2)
    np.testing.assert_allclose(o.shared.pos_ne_m[:, 0, 0], w.pos[:, 1])  # robot 0 heard robot 1
    w.step(np.zeros((2, 3, 2)))
    assert not w.observe().shared.fresh.any()  # 0.25 s later: nothing new (sent every 0.5 s)
    w.step(np.zeros((2, 3, 2)))
    assert w.observe().shared.fresh.all()


def upwind_for(w, seconds):
    tracks = [w.pos.copy()]
    for _ in range(int(seconds / w.s.dt_s)):  # straight upwind at full speed: at the walls
        w.step(np.broadcast_to(np.array([0.0, -1.0]), w.pos.shape).copy())
        tracks.append(w.pos.copy())
    return np.array(tracks)


def test_without_avoidance_the_walls_stop_the_robots():
    w = TurbulentWorld(TurbulentSetting(obstacles=True, wall_slide=False, warm_up_s=5.0), 3, np.random.default_rng(2))
    assert w.walls.shape == (3, 2, 4)
    upwind_for(w, 50.0)
    assert w.collisions.sum() > 0
    # a robot in line with the nearer wall is still east of it
    a, b = w.walls[:, 1, :2], w.walls[:, 1, 2:]
    n = w.pos[..., 0]
    in_line = (n >= np.minimum(a[:, 0], b[:, 0])[:, None]) & (n <= np.maximum(a[:, 0], b[:, 0])[:, None])
    assert in_line.any()
    assert (w.pos[..., 1][in_line] > np.broadcast_to(a[:, 1:2], n.shape)[in_line]).all()


def test_with_avoidance_they_slide_round_and_never_through():
    from gasswarm.fields.walls import crossings

    w = TurbulentWorld(TurbulentSetting(obstacles=True, warm_up_s=5.0), 3, np.random.default_rng(2))
    tracks = upwind_for(w, 80.0)
    for k in range(len(tracks) - 1):  # no step crosses a wall
        assert not crossings(tracks[k], tracks[k + 1], w.walls).any()
    assert (w.pos[..., 1] < w.walls[:, 0, 1][:, None]).mean() > 0.5  # most got past both walls
    n0, n1, e0, e1 = w.s.bounds_m
    assert (w.pos[..., 0] >= n0).all() and (w.pos[..., 0] <= n1).all() and (w.pos[..., 1] >= e0).all()


def test_mox_lag_slows_the_readings():
    fast = TurbulentWorld(TurbulentSetting(noise_sigma=0.0, warm_up_s=30.0), 3, np.random.default_rng(3))
    slow = TurbulentWorld(TurbulentSetting(noise_sigma=0.0, warm_up_s=30.0, mox=True), 3, np.random.default_rng(3))
    a, b = fast.observe().values, slow.observe().values
    assert a.sum() > 0  # some robot is in the plume
    assert (b <= a + 1e-9).all() and b.sum() < 0.2 * a.sum()  # one tick in: a fraction of it


def test_robots_that_deconvolve_read_what_the_lagging_sensors_met():
    kw = dict(noise_sigma=0.0, warm_up_s=30.0, mox=True)
    truth = TurbulentWorld(TurbulentSetting(noise_sigma=0.0, warm_up_s=30.0), 3, np.random.default_rng(3))
    raw = TurbulentWorld(TurbulentSetting(**kw), 3, np.random.default_rng(3))
    inverted = TurbulentWorld(TurbulentSetting(**kw, mox_deconvolve=True, mox_window_s=1.0), 3, np.random.default_rng(3))
    for _ in range(12):  # 3 s hovering where they started: the same plume in all three
        x, y, z = (w.observe().values for w in (truth, raw, inverted))
        for w in (truth, raw, inverted):
            w.step(np.zeros((3, 3, 2)))
    seen = x.sum()
    assert seen > 0 and y.sum() < 0.8 * seen  # the sensor has not caught up with the gas
    assert abs(z.sum() - seen) < abs(y.sum() - seen)  # the inverse is nearer what was there


def test_path_efficiency_divides_by_the_way_round_the_walls_and_by_the_straight_line_without():
    open_room = TurbulentWorld(TurbulentSetting(warm_up_s=1.0), 20, np.random.default_rng(4))
    np.testing.assert_array_equal(open_room.start_distance, open_room.distance_to_source())
    chicane = TurbulentWorld(TurbulentSetting(obstacles=True, warm_up_s=1.0), 20, np.random.default_rng(4))
    straight = chicane.distance_to_source()
    assert np.all(np.isfinite(chicane.start_distance)) and np.all(chicane.start_distance >= straight - 1e-9)
    assert np.median(chicane.start_distance / straight) > 1.02  # round both walls' free ends


def test_with_the_bridge_s_separation_two_robots_flown_at_each_other_keep_it():
    """min_separation_m: the live separation layer's law (min_separation_m + the buffer kept),
    where without it they only may not touch (0.6 m)."""
    # 3 m and 4 m kept (min_separation_m 2 and the buffer); without, 0.25 m steps stop short of 0.6 m
    for sep, buffer, least, most in ((2.0, 1.0, 2.9, 3.2), (2.0, 2.0, 3.9, 4.2), (None, 1.0, 0.6, 1.0)):
        s = TurbulentSetting(n_robots=2, min_separation_m=sep, separation_buffer_m=buffer, time_limit_s=60.0,
                             warm_up_s=1.0)
        w = TurbulentWorld(s, 3, np.random.default_rng(2))
        w.pos = np.array([[[0.0, 20.0], [0.0, 30.0]]] * 3)
        closest = np.inf
        for _ in range(160):  # 40 s, each heading for the other's start at full speed
            to = np.array([[0.0, 10.0], [0.0, -10.0]]) / 10.0
            w.step(np.broadcast_to(to, w.pos.shape))
            closest = min(closest, float(np.linalg.norm(w.pos[:, 0] - w.pos[:, 1], axis=-1).min()))
        assert least <= closest <= most, (sep, buffer, closest)


def test_flown_until_declared_the_robots_fly_on_past_the_source():
    w = TurbulentWorld(SMALL, 2, np.random.default_rng(0), end_on_arrival=False)
    w.pos = w.sources[:, None] + np.array([[0.1, 0.0], [3.0, 0.0], [-3.0, 0.0]])  # one at the source from the start
    w.step(np.ones(w.pos.shape) * 0.1)
    assert w.reached[:, 0].all() and not w.done_episode().any() and not w.over  # arrived, flying on
    w.ended[0] = True  # a robot of run 0 declared it
    before = w.pos.copy()
    w.step(np.ones(w.pos.shape) * 0.1)
    assert (w.pos[0] == before[0]).all() and (w.pos[1] != before[1]).all()
    assert w.metrics()["success"].all()  # scored by arrival still

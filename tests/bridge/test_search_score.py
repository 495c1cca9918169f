"""A live run scored as the simulator scores one (VehicleRun.arrival, runner.search_score)."""

import numpy as np

from gasswarm.bridge.runner import search_score
from gasswarm.batchsim.turbulent_world import ROBOT_RADIUS_M
from gasswarm.bridge.vehicle_run import VehicleRun


def run_along(points, times, seek_points=None) -> VehicleRun:
    r = VehicleRun("v", link=None, array=None, controller=None)
    r.track = [np.array(p, dtype=float) for p in points]
    r.track_t_s = list(times)
    r.seek_points = len(points) if seek_points is None else seek_points
    return r


def test_arrival_is_when_the_seek_first_came_within_half_a_metre_and_the_path_until_then():
    r = run_along([[10.5, 0.0], [5.0, 0.0], [0.4, 0.0], [0.0, 0.0]], [3.0, 5.0, 9.0, 10.0])
    a = r.arrival(np.zeros(2))
    assert a == {"time_s": 6.0, "run_time_s": 9.0, "path_m": 10.1, "path_efficiency": round(10.0 / 10.1, 3)}


def test_no_arrival_in_a_seek_that_never_came_close_nor_on_the_way_home():
    home = [[10.0, 0.0], [0.6, 0.0], [0.0, 0.0]]  # the last point: the flight home, not the seek
    assert run_along(home, [0.0, 1.0, 2.0], seek_points=2).arrival(np.zeros(2)) is None


def test_the_shortest_way_goes_round_the_plume_s_walls():
    # a wall across the straight line (north 0-20 m at east 5 m): round its free end at north 0,
    # kept the simulator's robot radius off it
    r = run_along([[5.0, 10.0], [-1.0, 5.0], [5.0, 0.0]], [0.0, 1.0, 2.0])
    a = r.arrival(np.array([5.0, 0.0]), walls_m=np.array([[[0.0, 5.0, 20.0, 5.0]]]))
    shortest = 2 * np.hypot(5.0, 5.0 + ROBOT_RADIUS_M)
    assert a["path_m"] == round(2 * np.hypot(6.0, 5.0), 3)
    assert a["path_efficiency"] == round((shortest - 0.5) / (2 * np.hypot(6.0, 5.0)), 3)


def test_the_run_s_score_is_the_first_vehicle_there_by_the_run_s_clock():
    early_seek = {"vehicle": "a", "arrival": {"time_s": 30.0, "run_time_s": 40.0, "path_m": 30.0, "path_efficiency": 0.9}}
    late_seek = {"vehicle": "b", "arrival": {"time_s": 20.0, "run_time_s": 35.0, "path_m": 25.0, "path_efficiency": 0.8}}
    never = {"vehicle": "c", "arrival": None}
    assert search_score([early_seek, late_seek, never])["vehicle"] == "b"  # first there, not the shortest seek
    assert search_score([never]) is None


def test_a_position_that_is_not_finite_is_no_position():
    r = run_along([[10.5, 0.0], [np.nan, 0.0], [5.0, 0.0], [0.4, 0.0]], [0.0, 1.0, 2.0, 3.0])
    a = r.arrival(np.zeros(2))
    assert a["path_m"] == 10.1 and a["time_s"] == 3.0

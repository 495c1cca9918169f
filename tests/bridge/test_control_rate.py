"""The control loop's rate, judged by the median gap between each vehicle's ticks over 5 s
windows: behind is told once an episode (with the figure), back once; vehicles starting their
flights, and one vehicle's long wait, are no slow loop."""

import pytest

from gasswarm.bridge.control_rate import WINDOW_S, ControlRate


def fly(rate: ControlRate, vehicles: int, hz: float, seconds: float, start_s: float = 0.0) -> float:
    """`vehicles` ticking `hz` times a second each, interleaved, for `seconds`."""
    n = int(seconds * hz)
    for k in range(n):
        for v in range(vehicles):
            rate.tick(f"v{v}", start_s + (k + v / vehicles) / hz)
    return start_s + n / hz


def test_a_loop_at_its_rate_says_nothing():
    said = []
    rate = ControlRate(10.0, said.append)
    fly(rate, 3, 10.0, 20.0)
    assert said == [] and not rate.behind and rate.worst_hz == pytest.approx(10.0, rel=0.01)


def test_a_loop_behind_is_told_once_with_its_figure_and_back_once():
    said = []
    rate = ControlRate(10.0, said.append)
    t = fly(rate, 250, 3.0, 3 * WINDOW_S)  # bench/swarm_load.py's 250 on one bridge
    assert len(said) == 1 and said[0].startswith("CONTROL LOOP BEHIND: 250 vehicles tick 3.0 times"), said
    assert rate.behind and rate.worst_hz == pytest.approx(3.0, rel=0.01)
    fly(rate, 250, 10.0, 3 * WINDOW_S, start_s=t)
    assert len(said) == 2 and said[1].startswith("control loop back at 10.0") and not rate.behind
    assert rate.worst_hz == pytest.approx(3.0, rel=0.01)  # the slowest window is kept


def test_flights_beginning_and_one_vehicle_s_wait_are_no_slow_loop():
    """One vehicle ticks alone, two more begin 2 s in; later one waits 1.5 s (PX4 entering
    OFFBOARD again) and one flies home (a new leg, 20 s after its seek ended)."""
    said = []
    rate = ControlRate(10.0, said.append)
    for k in range(200):
        t = k / 10.0
        for v in ("a", "b", "c") if t >= 2.0 else ("a",):
            if v == "b" and 10.0 < t < 11.5:
                continue  # its re-entry into OFFBOARD
            rate.tick(v, t)
    rate.begin("a")  # its flight home
    rate.tick("a", 40.0)
    fly(rate, 3, 10.0, 2 * WINDOW_S, start_s=40.1)
    assert said == [] and rate.worst_hz == pytest.approx(10.0, rel=0.01)


def test_a_tick_alone_judges_nothing():
    rate = ControlRate(10.0, lambda m: None)
    rate.tick("a", 0.0)
    rate.tick("a", 2 * WINDOW_S)  # one gap of 10 s: too few to judge a rate by
    assert rate.worst_hz is None and not rate.behind

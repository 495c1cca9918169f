"""The control loop's rate judged per vehicle over 5 s windows: behind is told once an episode
(with the figure), back once, and a window in which vehicles began or ended is not judged."""

import pytest

from gasswarm.bridge.control_rate import WINDOW_S, ControlRate


def fly(rate: ControlRate, vehicles: int, hz: float, seconds: float, start_s: float = 0.0) -> float:
    """`vehicles` ticking `hz` times a second each, interleaved, for `seconds`."""
    n = int(seconds * hz)
    for k in range(n):
        for v in range(vehicles):
            rate.tick(start_s + (k + v / vehicles) / hz, lambda: vehicles)
    return start_s + n / hz


def test_a_loop_at_its_rate_says_nothing():
    said = []
    rate = ControlRate(10.0, said.append)
    fly(rate, 3, 10.0, 20.0)
    assert said == [] and not rate.behind and rate.worst_hz == pytest.approx(10.0, rel=0.05)


def test_a_loop_behind_is_told_once_with_its_figure_and_back_once():
    said = []
    rate = ControlRate(10.0, said.append)
    t = fly(rate, 250, 3.0, 3 * WINDOW_S)  # bench/swarm_load.py's 250 on one bridge
    assert len(said) == 1 and said[0].startswith("CONTROL LOOP BEHIND: 250 vehicles tick 3.0 times")
    assert rate.behind and rate.worst_hz == pytest.approx(3.0, rel=0.05)
    fly(rate, 250, 10.0, 3 * WINDOW_S, start_s=t)
    assert len(said) == 2 and said[1].startswith("control loop back at 10.0") and not rate.behind
    assert rate.worst_hz == pytest.approx(3.0, rel=0.05)  # the slowest window is kept


def test_vehicles_starting_their_flights_are_not_a_slow_loop():
    """One vehicle ticks alone, then two more start 2 s into the window: 7.3 ticks a second per
    vehicle over it, at 10 each."""
    said = []
    count = [1]
    rate = ControlRate(10.0, said.append)
    t = 0.0
    for k in range(int(10 * WINDOW_S) + 1):
        t = k / 10.0
        if t >= 2.0:
            count[0] = 3
        for _ in range(count[0]):
            rate.tick(t, lambda: count[0])
    assert said == [] and rate.worst_hz is None  # that window not judged
    fly(rate, 3, 10.0, 2 * WINDOW_S, start_s=t + 0.1)
    assert said == [] and rate.worst_hz == pytest.approx(10.0, rel=0.05)

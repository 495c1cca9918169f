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
    assert "carries fewer vehicles per bridge: measure" in said[0]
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


def test_one_slow_vehicle_is_judged_once_it_has_ticked_enough():
    """One vehicle at 1 Hz (one bridge per drone, a slow plugin): 5 gaps in 5 s are too few, the
    window runs on until it holds MIN_GAPS."""
    said = []
    rate = ControlRate(10.0, said.append)
    for k in range(8):
        rate.tick("a", float(k))
    assert rate.worst_hz is None and said == []
    for k in range(8, 12):
        rate.tick("a", float(k))
    assert rate.worst_hz == pytest.approx(1.0) and said[0].startswith("CONTROL LOOP BEHIND: 1 vehicle tick 1.0")


def test_a_sped_up_clock_is_named_as_the_cause_it_may_be():
    """The demo at 10x on a loaded machine: 3 vehicles behind is the speed-up's doing."""
    said = []
    rate = ControlRate(10.0, said.append, speedup=10.0)
    fly(rate, 3, 5.0, 2 * WINDOW_S)
    assert "or a lower autopilot.speedup (now 10x)" in said[0], said


def test_a_leg_s_first_tick_follows_no_gap():
    """begin(): the flight home 20 s after the seek ended is no 20 s gap between two ticks."""
    rate = ControlRate(1.0, lambda m: None)
    for k in range(3):
        rate.tick("a", float(k))
    rate.begin("a")
    rate.tick("a", 22.0)
    assert rate._gaps == {"a": [1.0, 1.0]}


def test_a_vehicle_on_fast_sensor_frames_counts_once():
    """One vehicle ticking on its 43 Hz frames beside two behind at 3 Hz: behind (a pooled
    median of every gap would be the fast one's)."""
    said = []
    rate = ControlRate(10.0, said.append)
    for k in range(int(43 * WINDOW_S) + 1):
        rate.tick("fast", k / 43.0)
        if k % 14 == 0:
            rate.tick("b", k / 43.0)
            rate.tick("c", k / 43.0 + 0.01)
    assert rate.behind and rate.worst_hz == pytest.approx(3.07, rel=0.05), rate.worst_hz

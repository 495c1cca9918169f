import numpy as np

from gasswarm.config.controller_registry import build_controller
from gasswarm.controllers.stopping import StoppingRule
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from tests.helpers import state_at


def test_threshold_needs_consecutive_confirmation():
    rule = StoppingRule(threshold=10.0, confirm_ticks=3)
    levels = [5, 11, 12, 4, 11, 11]  # a two-tick excursion is not enough
    assert [rule.update(t, lv) for t, lv in enumerate(levels)] == [None] * 6
    assert rule.update(6, 11.0) == "source_found"


def test_no_progress_fires_after_the_window():
    rule = StoppingRule(no_progress_s=5.0, min_gain_frac=0.1)
    assert rule.update(0.0, 10.0) is None
    assert rule.update(3.0, 10.5) is None  # +5 %: not progress
    assert rule.update(5.0, 10.9) is None
    assert rule.update(5.1, 10.0) == "no_progress"


def test_progress_resets_the_window_and_nan_is_ignored():
    rule = StoppingRule(no_progress_s=5.0, min_gain_frac=0.1)
    for t, lv in [(0, 1.0), (4, 1.2), (8, 1.5), (12, 1.7)]:
        assert rule.update(t, lv) is None
    assert rule.update(13, float("nan")) is None


def _frame(t: float, valid) -> "SensorFrame":
    values = np.full(6, 300.0)
    return SensorFrame(time_s=t, raw=values, values=values, valid=np.asarray(valid, bool),
                       geometry=SensorGeometry.ring(6, 0.25))


def test_the_rule_reads_only_frames_the_controller_can_steer_by():
    # vector-sum with 2 valid sensors holds; a level above the alarm there is not a find
    ctl = build_controller("vector_sum", SensorGeometry.ring(6, 0.25), stopping={"source_threshold": 200.0})
    two = [True, True, False, False, False, False]
    for t in range(5):
        cmd = ctl.decide(_frame(0.1 * t, two), state_at(0.0, 0.0))
        assert cmd.hold and not cmd.done, cmd
    cmds = [ctl.decide(_frame(1.0 + 0.1 * t, [True] * 6), state_at(0.0, 0.0)) for t in range(3)]
    assert cmds[-1].done and cmds[-1].outcome == "source_found"
    # nor without a heading
    ctl.reset()
    for t in range(5):
        assert not ctl.decide(_frame(0.1 * t, [True] * 6), state_at(0.0, 0.0, yaw_rad=float("nan"))).done


def test_a_finished_search_starts_again_when_time_runs_backwards():
    ctl = build_controller("vector_sum", SensorGeometry.ring(6, 0.25), stopping={"source_threshold": 200.0})
    for t in range(3):
        cmd = ctl.decide(_frame(10.0 + 0.1 * t, [True] * 6), state_at(0.0, 0.0))
    assert cmd.done
    assert not ctl.decide(_frame(0.0, [True] * 6), state_at(0.0, 0.0)).done  # a new flight

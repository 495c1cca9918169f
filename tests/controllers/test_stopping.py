from gasswarm.controllers.stopping import StoppingRule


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

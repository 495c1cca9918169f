import json

import pytest

from gasswarm.cli import main
from gasswarm.experiments.sensor_count import EQ1_ROW, LIVE_ROW, PAPER_REMAINING_M, Settings, fit_for_beta, run


def test_cli_runs_on_a_tiny_budget(tmp_path, capsys):
    code = main(["experiment", "sensors", "--episodes", "4", "--steps", "15", "--counts", "3,30", "--json",
                 "--out", str(tmp_path)])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["rows"]
    assert {(r["controller"], r["sensors"]) for r in rows} == {
        (row, n) for row in (EQ1_ROW, LIVE_ROW, "source_estimator") for n in (3, 30)}
    assert next(r for r in rows if r["sensors"] == 3)["paper_m"] == PAPER_REMAINING_M[3]
    for key in ("csv", "markdown", "plot"):
        assert (tmp_path / out["files"][key].split("/")[-1]).stat().st_size > 100
    assert "| 3 | 41.48 |" in (tmp_path / "sensor_count.md").read_text()


def test_cli_rejects_bad_settings_without_traceback(capsys):
    assert main(["experiment", "sensors", "--counts", "2,10"]) == 2
    err = capsys.readouterr().err
    assert "sensor counts must be >= 3" in err and "Traceback" not in err


def test_more_sensors_end_closer_at_the_defaults():
    rows = run(Settings(counts=(3, 30, 300), episodes=30, controllers=("vector_sum",)))
    means = [r.mean_m for r in rows if r.controller == EQ1_ROW]
    assert means[0] > means[1] > means[2]


def test_the_live_row_flies_the_live_law_behind_the_sitl_response():
    """The two vector-sum rows meet the same noise: the live law behind ArduCopter's response
    flies other tracks from Eq. 1's (its lead, turn and scale speed act on the response)."""
    rows = run(Settings(counts=(30,), episodes=10, steps=40, controllers=("vector_sum",)))
    eq1, live = (next(r for r in rows if r.controller == name) for name in (EQ1_ROW, LIVE_ROW))
    assert eq1.distances_m != live.distances_m
    assert live.mean_m < 50.0


def test_fit_for_beta_spans_the_papers_range():
    fit = fit_for_beta(100.0)
    assert fit.value(0.0) == pytest.approx(1000.0) and fit.value(50.0) == pytest.approx(100.0)
    with pytest.raises(ValueError):
        fit_for_beta(40.0)

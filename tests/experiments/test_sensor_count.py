import json

import pytest

from gasswarm.cli import main
from gasswarm.experiments.sensor_count import PAPER_REMAINING_M, Settings, fit_for_beta, run


def test_cli_runs_on_a_tiny_budget(tmp_path, capsys):
    code = main(["experiment", "sensors", "--episodes", "4", "--steps", "15", "--counts", "3,30", "--json",
                 "--out", str(tmp_path)])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["rows"]
    assert {(r["controller"], r["sensors"]) for r in rows} == {
        ("vector_sum", 3), ("vector_sum", 30), ("source_estimator", 3), ("source_estimator", 30)}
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
    means = [r.mean_m for r in rows]
    assert means[0] > means[1] > means[2]


def test_fit_for_beta_spans_the_papers_range():
    fit = fit_for_beta(100.0)
    assert fit.value(0.0) == pytest.approx(1000.0) and fit.value(50.0) == pytest.approx(100.0)
    with pytest.raises(ValueError):
        fit_for_beta(40.0)

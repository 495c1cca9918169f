import json

import pytest

from gasswarm.cli import main

pytest.importorskip("torch")


def test_rl_experiment_runs_on_a_tiny_budget(tmp_path, capsys):
    code = main(["experiment", "rl-obstacles", "--episodes", "64", "--eval-episodes", "20", "--out", str(tmp_path),
                 "--json"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert [r["variant"] for r in result["rows"]] == ["0 obstacles", "20 obstacles"]
    for name in ("episodic_reward.png", "results.md", "results.json", "trajectories_0.png", "trajectories_1.png"):
        assert (tmp_path / name).stat().st_size > 100
    assert "| 20 obstacles |" in (tmp_path / "results.md").read_text()


def test_evaluate_cli_json_and_bad_controller(capsys):
    assert main(["evaluate", "--controller", "vector-sum", "--episodes", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 20 and 0.0 <= out["success_rate"] <= 1.0
    assert main(["evaluate", "--controller", "magic", "--episodes", "5"]) == 2
    assert "policy, policy:PATH, vector-sum or source-estimator" in capsys.readouterr().err

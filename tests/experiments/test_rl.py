import json

import numpy as np
import pytest

from gasswarm.cli import main
from gasswarm.experiments import rl

pytest.importorskip("torch")


def test_rl_experiment_runs_on_a_tiny_budget(tmp_path, capsys):
    code = main(["experiment", "rl-obstacles", "--episodes", "64", "--eval-episodes", "20", "--out", str(tmp_path),
                 "--json"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert [r["variant"] for r in result["convergence"]] == ["0 obstacles", "20 obstacles"]
    assert [r["setting"] for r in result["evaluation"]] == ["0 obstacles", "20 obstacles"]
    for name in ("episodic_reward.png", "results.md", "results.json", "trajectories_0.png", "trajectories_1.png"):
        assert (tmp_path / name).stat().st_size > 100
    assert "| 20 obstacles | 20 obstacles | off | 1 | 20 |" in (tmp_path / "results.md").read_text()


def test_the_formation_experiment_keeps_one_formation_per_run(tmp_path, capsys):
    """Both readings of the paper's random formation: one draw per run (from its seed, also
    used for the evaluation) and one per episode; two seeds, two formations, run in 2 jobs."""
    code = main(["experiment", "rl-formation", "--episodes", "64", "--eval-episodes", "10", "--seeds", "4,5",
                 "--jobs", "2", "--out", str(tmp_path), "--json"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    per_run = [r for r in result["convergence"] if r["variant"] == "random, one formation per run"]
    assert [r["formation"] for r in per_run] == [list(rl.random_formation_deg(s)) for s in (4, 5)]
    assert rl.random_formation_deg(4) != rl.random_formation_deg(5)
    assert len({r["policy"] for r in result["convergence"]}) == 6  # every run its own directory
    assert [(r["variant"], r["seed"]) for r in result["evaluation"]] == [
        (r["variant"], r["seed"]) for r in result["convergence"]]  # every seed's policy evaluated
    kinds = {r["variant"]: r["formation"] for r in result["convergence"]}
    assert kinds["uniform"] == "uniform" and kinds["random, new angles every episode"] == "random"


def test_convergence_reads_a_curve_that_rises_then_levels():
    rng = np.random.default_rng(0)
    episodes = np.arange(10_000)
    level = np.minimum(episodes / 4000, 1.0) * 20.0
    c = rl.convergence(level + rng.normal(0, 1.0, episodes.size))
    assert abs(c["final"] - 20.0) < 0.2 and abs(c["last_gain"]) < 0.2
    assert 3500 < c["reached_90_at"] < 3900  # 90 % of the rise at episode 3600 (+ half the window's lag)
    rising = rl.convergence(episodes / 500.0)
    assert rising["last_gain"] > 1.5  # still rising


def test_rl_experiment_bad_arguments_are_named(capsys):
    assert main(["experiment", "rl-ppo", "--seeds", "one"]) == 2
    assert "--seeds must be comma-separated integers, got 'one'" in capsys.readouterr().err
    assert main(["experiment", "rl-ppo", "--jobs", "0"]) == 2
    assert "gasswarm experiment rl-ppo: --jobs must be >= 1, got 0" in capsys.readouterr().err


def test_evaluate_shields_a_policy_trained_with_the_shield_unless_told(capsys):
    for flags, shield in (([], True), (["--no-shield"], False)):
        assert main(["evaluate", "--obstacles", "20", "--episodes", "20", "--json", *flags]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["shield"] is shield
        assert (out["episodes_with_collision"] == 0.0) if shield else True


def test_evaluate_cli_json_and_bad_controller(capsys):
    assert main(["evaluate", "--controller", "vector_sum", "--episodes", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 20 and 0.0 <= out["success_rate"] <= 1.0
    assert main(["evaluate", "--controller", "magic", "--episodes", "5"]) == 2
    assert "controller must be policy, policy:PATH or a registered kind (infotaxis, moth_cast" in capsys.readouterr().err

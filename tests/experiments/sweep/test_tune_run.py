"""A small sweep on Ray Tune, on the loopback Ray head (tests/experiments/conftest.py)."""

import json
from pathlib import Path

import pytest

from gasswarm.cli import main

pytestmark = pytest.mark.xdist_group("ray")
pytest.importorskip("torch")


def test_asha_stops_a_trial_that_falls_behind_and_keeps_its_directory(ray_head, tmp_path, capsys):
    """Two trials one after the other (the order, and so ASHA's decision, is then fixed: training
    is seeded): the second, with a learning rate too small to learn, is behind the first at the
    rung after 2 updates and is stopped there. Its run directory stays, without a policy."""
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text("train: train_paper.yaml\noverrides: {total_episodes: 320, batch_episodes: 32}\n"
                   "search:\n  learning_rate: {grid: [0.01, 0.00001]}\nmethod: asha\nmax_concurrent: 1\n"
                   "asha: {grace_updates: 2, reduction_factor: 2}\n"
                   "evaluate: {episodes: 10, worlds: [{n_obstacles: 0}, {n_obstacles: 20}]}\n")
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "out"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    trials = {t["params"]["learning_rate"]: t for t in result["trials"]}
    assert trials[0.01]["status"] == "completed" and trials[0.01]["episodes"] == 320
    slow = trials[0.00001]
    assert slow["status"] == "stopped early" and slow["episodes"] < 320 and slow["policy"] is None
    assert slow["attempts"] == 1
    dirs = list((tmp_path / "out" / "trials").iterdir())
    assert len(dirs) == 2
    for d in dirs:
        (run,) = d.iterdir()  # one attempt each: a training run directory
        assert (run / "episodic_rewards.csv").exists()
    assert sum((run / "policy.npz").exists() for d in dirs for run in d.iterdir()) == 1
    for name in ("config.json", "episodic_rewards.csv", "summary.json"):  # the completed one: `gasswarm train`'s files
        assert (Path(trials[0.01]["run_dir"]) / name).exists()
    assert any(Path(trials[0.01]["run_dir"]).glob("events.out.tfevents.*"))
    best = result["best"]
    assert best["params"] == {"learning_rate": 0.01} and (tmp_path / "out" / "best" / "policy.npz").exists()
    assert [e["world"] for e in best["evaluation"]] == ["default world", "n_obstacles 20"]
    assert "| 0.01 | " in (tmp_path / "out" / "sweep.md").read_text()


def test_a_trial_that_fails_on_its_own_reports_its_error_and_is_not_rerun(monkeypatch, tmp_path):
    """Tune reruns a trial that raises (FailureConfig, meant for a lost worker): the trial's own
    error is its last report instead, after the rewards it reported, and nothing is raised."""
    from types import SimpleNamespace

    from ray import tune

    from gasswarm.experiments.sweep import tune_run

    reports = []
    monkeypatch.setattr(tune, "report", reports.append)
    monkeypatch.setattr(tune, "get_context", lambda: SimpleNamespace(get_trial_id=lambda: "t0"))

    def train(args, progress, log, report):
        report(32, 0.5)
        raise ValueError("these two values do not go together")

    monkeypatch.setattr(tune_run, "train", train)
    base = {"total_episodes": 64, "batch_episodes": 32}
    tune_run.trial({"learning_rate": 0.01}, base, str(tmp_path))
    assert reports == [{"reward": 0.5, "episodes": 32},
                       {"reward": 0.5, "episodes": 32, "error": "ValueError: these two values do not go together"}]

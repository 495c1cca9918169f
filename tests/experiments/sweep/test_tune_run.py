"""A small sweep on Ray Tune, on the loopback Ray head (tests/experiments/conftest.py)."""

import json

import pytest

from gasswarm.cli import main

pytestmark = pytest.mark.xdist_group("fixed_ports")  # not beside the SITL flights: conftest
pytest.importorskip("torch")


def test_a_grid_sweep_trains_every_point_and_evaluates_the_best(ray_head, tmp_path, capsys):
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text("train: train_paper.yaml\noverrides: {total_episodes: 128, batch_episodes: 32}\n"
                   "search:\n  learning_rate: {grid: [0.001, 0.01]}\n  world.shield: {grid: [false]}\n"
                   "evaluate: {episodes: 20, worlds: [{n_obstacles: 0}, {n_obstacles: 20}]}\n")
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "out"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    trials = result["trials"]
    assert sorted((t["params"]["learning_rate"], t["params"]["world.shield"]) for t in trials) == [
        (0.001, False), (0.01, False)]  # a dotted field reaches into the world
    for t in trials:  # each a training run directory like `gasswarm train`'s
        assert t["status"] == "completed" and t["episodes"] == 128
        run = tmp_path / "out" / "trials"
        assert t["run_dir"].startswith(str(run))
        files = {p.name for p in (run / t["run_dir"][len(str(run)) + 1:]).iterdir()}
        assert {"config.json", "episodic_rewards.csv", "policy.npz", "summary.json", "checkpoints"} <= files
        assert any(name.startswith("events.out.tfevents.") for name in files)
        summary = json.loads((tmp_path / "out" / "trials" / t["run_dir"][len(str(run)) + 1:] / "summary.json").read_text())
        assert summary["final_windowed_reward"] == pytest.approx(t["reward"], abs=1e-4)
    best = result["best"]
    assert best["reward"] == max(t["reward"] for t in trials)
    assert (tmp_path / "out" / "best" / "policy.npz").exists()
    assert [e["world"] for e in best["evaluation"]] == ["default world", "n_obstacles 20"]
    assert all(e["episodes"] == 20 for e in best["evaluation"])
    assert "| 0.01 | " in (tmp_path / "out" / "sweep.md").read_text()


def test_asha_stops_a_trial_that_falls_behind_and_keeps_its_directory(ray_head, tmp_path, capsys):
    """Two trials one after the other (the order, and so ASHA's decision, is then fixed: training
    is seeded): the second, with a learning rate too small to learn, is behind the first at the
    rung after 2 updates and is stopped there. Its run directory stays, without a policy."""
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text("train: train_paper.yaml\noverrides: {total_episodes: 320, batch_episodes: 32}\n"
                   "search:\n  learning_rate: {grid: [0.01, 0.00001]}\nmethod: asha\nmax_concurrent: 1\n"
                   "asha: {grace_updates: 2, reduction_factor: 2}\nevaluate: {episodes: 10}\n")
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "out"), "--json"]) == 0
    trials = {t["params"]["learning_rate"]: t for t in json.loads(capsys.readouterr().out)["trials"]}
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

"""Experiments on a real Ray cluster: a head on loopback with 2 CPUs (conftest.ray_head)."""

import json
import os
import signal
import socket
import subprocess
import sys
import threading

import pytest

from gasswarm.experiments import rl
from gasswarm.experiments import sensor_count as sc
from gasswarm.experiments.executors import ExecutorError, Task
from gasswarm.experiments.executors.ray_cluster import RayExecutor

pytestmark = pytest.mark.xdist_group("ray")

SMALL = sc.Settings(counts=(3, 30), episodes=10, steps=30)


def test_ray_listens_on_loopback_only(ray_head):
    """Every socket the head and its workers listen on, after a task has run (the workers start
    on demand), is on 127.0.0.1."""
    from tests.experiments.conftest import ray_listeners

    with RayExecutor() as ex:
        ex.map([Task("one", pow, (2, 2)), Task("two", pow, (3, 2))])
    found = ray_listeners()
    assert len(found) >= 3, found  # the GCS, the raylet, the object manager, ...: looked at, not missed
    assert {(ip, port) for ip, port, loopback in found if not loopback} == set()


def test_the_sensors_experiment_on_ray_is_the_one_run_here(ray_head):
    here = sc.run(SMALL)
    with RayExecutor() as ex:
        on_ray = sc.run(SMALL, executor=ex)
    assert [r.public() for r in on_ray] == [r.public() for r in here]
    assert [r.distances_m for r in on_ray] == [r.distances_m for r in here]
    assert ex.summary()["workers"] == 2 and ex.summary()["tasks"] == len(here)


def _comparable(result: dict) -> str:
    """The experiment's JSON without what differs between any two runs: wall times and paths."""
    drop = {"train_seconds", "policy", "controller", "out", "plot"}
    clean = lambda x: {k: clean(v) for k, v in x.items() if k not in drop} if isinstance(x, dict) else \
        [clean(v) for v in x] if isinstance(x, list) else x  # noqa: E731
    return json.dumps(clean(result), sort_keys=True)


def test_the_formation_experiment_on_ray_is_the_one_run_here(ray_head, tmp_path):
    pytest.importorskip("torch")
    quiet = lambda *a: None  # noqa: E731
    # 2 updates of 64 episodes a run: what could differ (the optimiser's state, threads) builds up
    here = rl.run("rl-formation", episodes=128, eval_episodes=10, seeds=(4,), out=tmp_path / "here", log=quiet)
    with RayExecutor() as ex:
        on_ray = rl.run("rl-formation", episodes=128, eval_episodes=10, seeds=(4,), out=tmp_path / "ray", log=quiet,
                        executor=ex)
    assert _comparable(on_ray) == _comparable(here)
    assert ex.summary()["backend"] == "ray" and ex.summary()["tasks"] == 3 + 3
    for row in on_ray["convergence"]:  # each run unpacked here, a training run directory like any other
        run_dir = (tmp_path / "ray" / "runs" / row["policy"]).parent
        assert str(run_dir).startswith(str(tmp_path / "ray" / "runs"))
        assert any(run_dir.glob("events.out.tfevents.*")) and (run_dir / "episodic_rewards.csv").exists()
    assert len({r["policy"] for r in on_ray["convergence"]}) == 3


def test_a_worker_killed_mid_task_is_retried_and_the_table_is_whole(ray_head):
    """The live law's row (600 decisions of 100 sensors, about 2 s of work) loses its worker to
    SIGKILL as soon as it starts (within a poll, 0.2 s); Ray runs it again, and the rows are
    those of the run here."""
    settings = sc.Settings(counts=(100,), episodes=20, steps=60, controllers=("vector_sum",))
    here = sc.run(settings)
    killed, told = [], []
    with RayExecutor() as ex:
        def kill_the_live_row(counts) -> None:
            told.append(counts)  # what the progress bar shows
            if not killed and 1 in ex.pids:
                killed.append(ex.pids[1])
                os.kill(ex.pids[1], signal.SIGKILL)

        on_ray = sc.run(settings, executor=ex, listener=kill_the_live_row)
    assert killed
    assert ex.summary()["retried"] == 1 and told[-1].retried == 1 and told[-1].done == len(on_ray)
    assert [r.public() for r in on_ray] == [r.public() for r in here]


def test_the_command_line_joins_a_cluster_by_its_address(ray_head, tmp_path):
    address = ray_head
    env = {k: v for k, v in os.environ.items() if k != "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"}  # a user's shell
    cmd = [sys.executable, "-m", "gasswarm", "experiment", "sensors", "--counts", "3,30", "--episodes", "10",
           "--steps", "30", "--json", "--out", str(tmp_path), "--cluster", "ray", "--ray-address", address]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout)["rows"] == [r.public() for r in sc.run(SMALL)]
    assert f"6 tasks on ray at {address} (2 workers)" in done.stderr


def test_a_cluster_that_cannot_be_reached_is_named(capsys, tmp_path):
    from gasswarm.cli import main

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["experiment", "sensors", "--counts", "3", "--cluster", "ray", "--ray-address", f"127.0.0.1:{port}",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"gasswarm experiment sensors: cannot reach the Ray cluster at 127.0.0.1:{port}" in err
    assert "ray start --head" in err
    assert main(["experiment", "sensors", "--cluster", "ray", "--ray-address", "nowhere"]) == 2
    assert "--ray-address 'nowhere': expected auto, HOST:PORT or ray://HOST:PORT" in capsys.readouterr().err


def test_a_port_that_answers_but_is_no_ray_is_an_error_in_bounded_time(tmp_path):
    """ray.init to a socket that accepts and says nothing retried for ever; the executor gives up
    after CONNECT_TIMEOUT_S (3 s here), names the address, and the process exits."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    held = []
    threading.Thread(target=lambda: [held.append(server.accept()) for _ in range(64)], daemon=True).start()
    port = server.getsockname()[1]
    script = ("from gasswarm.experiments.executors import ray_cluster as rc, ExecutorError\n"
              "rc.CONNECT_TIMEOUT_S = 3\n"
              f"try:\n    rc.RayExecutor('127.0.0.1:{port}')\nexcept ExecutorError as e:\n    print(e)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    server.close()
    assert f"cannot connect to a Ray cluster at 127.0.0.1:{port}: no answer within 3 s" in done.stdout, done.stderr[-2000:]


def test_a_task_that_fails_on_ray_is_named_with_its_own_error(ray_head):
    with RayExecutor() as ex, pytest.raises(ExecutorError, match=r"task 'broken' failed: ValueError: invalid literal"):
        ex.map([Task("broken", int, ("seven",))])

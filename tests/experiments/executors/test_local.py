import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gasswarm.experiments import sensor_count as sc
from gasswarm.experiments.executors import ExecutorChoice, ExecutorError, Task, TaskCounts
from gasswarm.experiments.executors.local import InProcessExecutor, PoolExecutor

SMALL = sc.Settings(counts=(3, 10), episodes=8, steps=20)


def test_a_process_pool_gives_the_rows_of_the_run_in_this_process():
    here = sc.run(SMALL)
    seen = []
    with PoolExecutor(2) as pool:
        pooled = sc.run(SMALL, executor=pool, listener=seen.append)
    assert [r.public() for r in pooled] == [r.public() for r in here]
    assert [r.distances_m for r in pooled] == [r.distances_m for r in here]
    assert seen[-1] == TaskCounts(total=len(here), done=len(here), running=0, retried=0)
    assert pool.summary() | {"seconds": 0} == {"backend": "process-pool", "workers": 2, "tasks": len(here),
                                                "retried": 0, "seconds": 0}


@pytest.mark.parametrize("executor", [InProcessExecutor, lambda: PoolExecutor(2)], ids=["in-process", "pool"])
def test_a_failing_task_is_named_with_its_error(executor):
    tasks = [Task("fine", int, ("3",)), Task("N=7 / broken", int, ("seven",))]
    with executor() as ex, pytest.raises(ExecutorError, match=r"task 'N=7 / broken' failed: ValueError: invalid literal"):
        ex.map(tasks)


def test_results_come_in_the_tasks_order():
    tasks = [Task(str(k), pow, (k, 2)) for k in range(6)]
    with PoolExecutor(2) as pool:
        assert pool.map(tasks) == [k * k for k in range(6)]
    assert InProcessExecutor().map(tasks) == [k * k for k in range(6)]


@pytest.mark.parametrize("kwargs, message", [
    ({"cluster": "slurm"}, "--cluster must be one of local, ray, got 'slurm'"),
    ({"jobs": 0}, "--jobs must be >= 1, got 0"),
    ({"ray_address": "auto"}, "--ray-address 'auto' needs --cluster ray"),
    ({"cluster": "ray", "ray_address": "auto", "jobs": 2}, "--jobs 2 with --ray-address: the cluster's CPUs decide"),
])
def test_a_bad_choice_names_the_flag_and_the_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ExecutorChoice(**kwargs)


def test_the_choice_builds_the_backend_it_names():
    assert isinstance(ExecutorChoice().build(), InProcessExecutor)
    pool = ExecutorChoice(jobs=3).build()
    assert isinstance(pool, PoolExecutor) and pool.workers == 3


def test_without_ray_the_cluster_backend_says_how_to_install_it(monkeypatch, capsys, tmp_path):
    from gasswarm.cli import main

    monkeypatch.setitem(__import__("sys").modules, "ray", None)  # as if the extra were not installed
    monkeypatch.setenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "1")  # restored after: the executor sets it
    with pytest.raises(ExecutorError, match=r"pip install 'gasswarm\[cluster\]'"):
        ExecutorChoice(cluster="ray").build()
    assert main(["experiment", "sensors", "--counts", "3", "--cluster", "ray", "--out", str(tmp_path)]) == 2
    assert "gasswarm experiment sensors: --cluster ray needs Ray, which is not installed: pip install " \
           "'gasswarm[cluster]'" in capsys.readouterr().err


def test_evaluate_over_seeds_runs_a_task_per_seed_with_the_figures_of_each_seed_alone(capsys, tmp_path):
    import json

    from gasswarm.cli import main

    assert main(["evaluate", "--controller", "vector_sum", "--episodes", "12", "--seeds", "0,3", "--jobs", "2",
                 "--json"]) == 0
    out = capsys.readouterr()
    many = json.loads(out.out)
    assert many["seeds"] == [0, 3] and "2 tasks on process-pool (2 workers)" in out.err
    for row in many["per_seed"]:
        assert main(["evaluate", "--controller", "vector_sum", "--episodes", "12", "--seed", str(row["seed"]),
                     "--json"]) == 0
        alone = json.loads(capsys.readouterr().out)
        assert {k: v for k, v in row.items() if k != "seed"} == {k: v for k, v in alone.items() if k != "shield"}
    rates = [r["success_rate"] for r in many["per_seed"]]
    assert many["mean"]["success_rate"] == round(sum(rates) / 2, 4)
    assert main(["evaluate", "--seeds", "0,x"]) == 2
    assert "gasswarm evaluate: --seeds must be comma-separated integers, got '0,x'" in capsys.readouterr().err
    assert main(["evaluate", "--controller", f"policy:{tmp_path / 'none.npz'}", "--shield", "--seeds", "0"]) == 2
    assert "none.npz" in capsys.readouterr().err


def test_the_progress_bar_follows_the_tasks():
    from gasswarm.experiments.executors.progress import TaskProgress

    with TaskProgress("squares", enabled=True) as bar:
        InProcessExecutor().map([Task(str(k), pow, (k, 2)) for k in range(3)], bar)
    assert bar.last == TaskCounts(total=3, done=3, running=0, retried=0)



def _spawned_children(pid: int) -> list[int]:
    """The pool's worker processes of `pid` (multiprocessing's spawn_main), from /proc."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (entry / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
        if ppid == pid and b"spawn_main" in cmdline:
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    """A pool worker still running at `pid` (not a zombie, nor a process that took the pid since)."""
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
        return state != "Z" and b"spawn_main" in (Path("/proc") / str(pid) / "cmdline").read_bytes()
    except (OSError, IndexError):
        return False


def test_sigterm_to_the_cli_stops_its_pool_workers_too(tmp_path):
    """Killed outright, `gasswarm experiment --jobs 2` left its two workers computing under
    init; now SIGTERM ends it as Ctrl-C does, workers and all. The bounds are generous: a
    loaded machine spawns slowly, and the tasks (a turbulent setting for infotaxis) take a
    minute each, so a worker that outlived its parent would still be found."""
    workers: list[int] = []
    proc = subprocess.Popen([sys.executable, "-m", "gasswarm", "experiment", "turbulent", "--jobs", "2",
                             "--settings", "wind 1.0 m/s", "--controllers", "infotaxis,swarm_infotaxis",
                             "--no-plots", "--out", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120.0
        while len(workers := _spawned_children(proc.pid)) < 2 and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.2)
        assert len(workers) == 2, workers
        time.sleep(2.0)  # into their tasks
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60.0)
        assert proc.returncode == 130 and b"gasswarm: interrupted" in err and b"Traceback" not in err, err
        deadline = time.monotonic() + 30.0
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(_alive(w) for w in workers), workers
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for w in workers:  # what a failure here would leave running
            if _alive(w):
                os.kill(w, signal.SIGKILL)

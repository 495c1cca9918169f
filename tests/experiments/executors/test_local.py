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


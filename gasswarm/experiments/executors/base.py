"""The executor interface: a list of Tasks in, their results out in the same order.

A Task is one unit of an experiment (a setting and controller, a training run, a block of
held-out maps): a module-level function and its arguments, both picklable, so a process pool
or a Ray worker on another machine runs the same call. A task must not depend on where or
after what it runs: its seed is in its arguments. That is what makes the results of every
backend the same."""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable


class ExecutorError(RuntimeError):
    """A backend that cannot run the tasks (a cluster that cannot be reached, a missing extra)
    or a task that failed for good: the message names which."""


@dataclass(frozen=True)
class Task:
    label: str  # for progress and errors: "N=30 / vector_sum", "rl-formation uniform seed 2"
    fn: Callable[..., Any]  # module-level (picklable by reference)
    args: tuple = ()


@dataclass(frozen=True)
class TaskCounts:
    """Where a map of tasks stands: what a progress bar shows."""

    total: int
    done: int
    running: int
    retried: int  # attempts beyond each task's first (a worker that died mid-task)


Listener = Callable[[TaskCounts], None]


class Executor(ABC):
    """Runs tasks; `summary()` says how (the backend, its workers, the retries)."""

    name = "executor"

    def __init__(self) -> None:
        self.tasks_run = 0
        self.retried = 0
        self.seconds = 0.0

    def map(self, tasks: list[Task], listener: Listener | None = None) -> list[Any]:
        """Every task's result, in the tasks' order. A task that fails (after the backend's
        retries) raises ExecutorError naming it, with the task's own error as the cause."""
        t0 = time.perf_counter()
        try:
            return self._map(list(tasks), listener or (lambda counts: None))
        finally:
            self.tasks_run += len(tasks)
            self.seconds += time.perf_counter() - t0

    @abstractmethod
    def _map(self, tasks: list[Task], listener: Listener) -> list[Any]: ...

    @property
    def workers(self) -> int:
        return 1

    def summary(self) -> dict:
        return {"backend": self.name, "workers": self.workers, "tasks": self.tasks_run, "retried": self.retried,
                "seconds": round(self.seconds, 2)}

    def close(self) -> None:
        """Let go of the workers (a Ray cluster this executor started is stopped)."""

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def failed(task: Task, error: BaseException) -> ExecutorError:
    return ExecutorError(f"task {task.label!r} failed: {type(error).__name__}: {error}")

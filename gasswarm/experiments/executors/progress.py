"""A rich progress bar over an executor's tasks: done of total, running, retried."""

from __future__ import annotations

import sys

from gasswarm.experiments.executors.base import TaskCounts


class TaskProgress:
    """A listener for Executor.map; draws only on a terminal (a log or a pipe gets none)."""

    def __init__(self, label: str, enabled: bool | None = None) -> None:
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._bar = None
        self._task = None
        self.last: TaskCounts | None = None

    def __enter__(self) -> "TaskProgress":
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[state]}"), TimeElapsedColumn(),
                                 console=Console(stderr=True))
            self._task = self._bar.add_task(self.label, total=None, state="")
            self._bar.start()
        return self

    def __call__(self, counts: TaskCounts) -> None:
        self.last = counts
        if self._bar is not None:
            self._bar.update(self._task, total=counts.total, completed=counts.done,
                             state=f"{counts.running} running, {counts.retried} retried")

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

"""The two backends on this machine: in this process (the default), and a pool of worker
processes (`--jobs N`)."""

from __future__ import annotations

import multiprocessing
import signal
import threading
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from gasswarm.experiments.executors.base import Executor, Listener, Task, TaskCounts, failed


class InProcessExecutor(Executor):
    """One task after the other, here."""

    name = "in-process"

    def _map(self, tasks: list[Task], listener: Listener) -> list[Any]:
        results = []
        for task in tasks:
            listener(TaskCounts(len(tasks), len(results), 1, 0))
            try:
                results.append(task.fn(*task.args))
            except Exception as e:
                raise failed(task, e) from e
        listener(TaskCounts(len(tasks), len(results), 0, 0))
        return results


class PoolExecutor(Executor):
    """`jobs` worker processes on this machine (spawned: a fork of a process holding torch's
    threads can hang)."""

    name = "process-pool"

    def __init__(self, jobs: int) -> None:
        super().__init__()
        if jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {jobs}")
        self.jobs = jobs

    @property
    def workers(self) -> int:
        return self.jobs

    def _map(self, tasks: list[Task], listener: Listener) -> list[Any]:
        results: list[Any] = [None] * len(tasks)
        pool = ProcessPoolExecutor(self.jobs, mp_context=multiprocessing.get_context("spawn"))
        previous = _sigterm_as_interrupt()
        try:
            pending = {pool.submit(t.fn, *t.args): i for i, t in enumerate(tasks)}
            done = 0
            while pending:
                # a call handed to a worker's queue counts as running: at most jobs really are
                listener(TaskCounts(len(tasks), done, min(sum(f.running() for f in pending), self.jobs), 0))
                finished, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                for f in finished:
                    i = pending.pop(f)
                    try:
                        results[i] = f.result()
                    except Exception as e:
                        raise failed(tasks[i], e) from e
                    done += 1
        except BaseException:  # a failed task, Ctrl-C, SIGTERM: the rest are not waited for
            _stop(pool)
            raise
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
        pool.shutdown()
        listener(TaskCounts(len(tasks), done, 0, 0))
        return results


def _sigterm_as_interrupt():
    """While the pool runs, SIGTERM (kill, pkill) ends the map as Ctrl-C does, so its workers
    are stopped too: killed outright, the parent left them computing under init (ppid 1). The
    handler it replaced, or None where none can be set (not the main thread) or one is set."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.getsignal(signal.SIGTERM)
    if previous not in (signal.SIG_DFL, None):  # the caller's own (a flight's): left to it
        return None

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    return previous


def _stop(pool: ProcessPoolExecutor) -> None:
    """No more tasks, and the workers' running ones ended: shutdown(cancel_futures) alone lets a
    worker finish the task it has (minutes, for a turbulent setting)."""
    workers = list((getattr(pool, "_processes", None) or {}).values())  # no public handle on them (3.11)
    pool.shutdown(wait=False, cancel_futures=True)
    for w in workers:
        if w.is_alive():
            w.terminate()
    for w in workers:
        w.join(timeout=5.0)

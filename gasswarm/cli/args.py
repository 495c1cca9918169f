"""Argument types shared by the subcommands."""

from __future__ import annotations

import argparse


def pair(text: str, n: int, what: str) -> tuple[float, ...]:
    """'A,B[,C]' -> n floats; an argparse error naming the flag otherwise."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n:
        raise argparse.ArgumentTypeError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return values


def interrupt(signum, frame) -> None:
    """A signal handler that lands the swarm the way Ctrl-C does."""
    raise KeyboardInterrupt


def add_executor_args(parser: argparse.ArgumentParser) -> None:
    """--jobs, --cluster, --ray-address: where the command's tasks run (experiments/executors)."""
    parser.add_argument("--jobs", type=int, default=None,
                        help="tasks at a time: worker processes on this machine (default: one task at a time, in "
                             "this process), or with --cluster ray the CPUs of the Ray started here (default all)")
    parser.add_argument("--cluster", choices=("local", "ray"), default="local",
                        help="local (default) or ray: every task a Ray task (pip install 'gasswarm[cluster]')")
    parser.add_argument("--ray-address", default=None,
                        help="with --cluster ray: auto (the cluster `ray start` runs here), HOST:PORT or "
                             "ray://HOST:PORT; default: start a Ray on this machine, on loopback")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (there is none off a terminal)")


def executor_from_args(args, command: str):
    """The executor the flags ask for, or None after printing what is wrong (the flag, the
    value, what is allowed; an unreachable cluster by its address)."""
    import sys

    from gasswarm.experiments.executors import ExecutorChoice, ExecutorError

    try:
        return ExecutorChoice(args.jobs, args.cluster, args.ray_address).build()
    except (ValueError, ExecutorError) as e:
        print(f"{command}: {e}", file=sys.stderr)
        return None


def task_progress(args, label: str):
    """The rich progress bar over the command's tasks (off with --no-progress or off a terminal)."""
    from gasswarm.experiments.executors.progress import TaskProgress

    return TaskProgress(label, enabled=False if getattr(args, "no_progress", False) or getattr(args, "json", False)
                        else None)

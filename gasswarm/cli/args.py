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

"""`gasswarm can-bench` and `can-sim`: a CAN gas-sensor array on the bench, and emulated boards."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gasswarm.config import load_scenario


def add_parsers(sub) -> None:
    cb = sub.add_parser("can-bench", help="live view of a CAN gas-sensor array, with the heading it implies")
    cb.add_argument("config", type=Path)
    cb.add_argument("--record", type=Path, help="record the bus (.asc, .blf, .log: python-can's formats)")
    cb.add_argument("--duration", type=float, default=None, help="seconds, default until Ctrl-C")
    cb.add_argument("--no-live", action="store_true")
    cb.add_argument("--json", action="store_true", help="print the final state as JSON")
    cs = sub.add_parser("can-sim", help="emulate each vehicle's sensor board on CAN from the plume and telemetry")
    cs.add_argument("config", type=Path)
    cs.add_argument("--drop", help="sensor indices to silence, comma-separated (fault injection)")
    cs.add_argument("--drop-at", type=float, default=10.0, help="vehicle seconds after start")
    cs.add_argument("--drop-for", type=float, default=5.0, help="vehicle seconds")
    cs.add_argument("--duration", type=float, default=None, help="wall seconds, default until Ctrl-C")
    cb.set_defaults(run=_bench)
    cs.set_defaults(run=_simulate)


def _bench(args: argparse.Namespace) -> int:
    from gasswarm.cli import can_tools

    live = not args.no_live and not args.json and sys.stderr.isatty()
    return can_tools.bench(load_scenario(args.config), args.record, args.duration, live, args.json)


def _simulate(args: argparse.Namespace) -> int:
    from gasswarm.cli import can_tools

    return can_tools.simulate(load_scenario(args.config), _dropouts(args), args.duration)


def _dropouts(args):
    from gasswarm.emulators.can_board import SensorDropout

    if not args.drop:
        return ()
    return (SensorDropout(tuple(int(x) for x in args.drop.split(",")), args.drop_at, args.drop_for),)

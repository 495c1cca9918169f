"""The `gasswarm` command line: one module per group of subcommands (`fly`: fly, demo, examples,
sitl up; `logs`: report, replay; `mock`: mock-autopilot; `experiments`: experiment, train, sweep,
evaluate; `can`: can-bench, can-sim; `plugins`: plugins). A user's mistake is one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations

import argparse
import sys

from can import CanError

from gasswarm.bridge.link.vehicle_link import LinkError
from gasswarm.cli import can, experiments, fly, logs, mock, plugins
from gasswarm.config import ConfigError
from gasswarm.autopilots.mock.process import MockProcessError
from gasswarm.autopilots.sitl import SitlError
from gasswarm.experiments.executors import ExecutorError

# modules of the `rl` extra: training and the RL experiments need them, flying does not
RL_MODULES = ("torch", "gymnasium", "pettingzoo", "tensorboard")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gasswarm", description="Gas-sensing drone swarms on MAVLink autopilots.")
    sub = p.add_subparsers(dest="command", required=True)
    for group in (fly, logs, experiments, can, mock, plugins):
        group.add_parsers(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except ConfigError as e:
        print(f"gasswarm: {e}", file=sys.stderr)
        return 2
    except ExecutorError as e:  # a task that failed, a cluster lost; a task without the rl extra says so
        if isinstance(e.__cause__, ModuleNotFoundError) and _rl_module(e.__cause__):
            return _needs_rl(args, e.__cause__)
        print(f"gasswarm: {e}", file=sys.stderr)
        return 1
    except (LinkError, MockProcessError, SitlError, CanError) as e:
        print(f"gasswarm: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("gasswarm: interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as e:
        if not _rl_module(e):
            raise
        return _needs_rl(args, e)


def _rl_module(e: ModuleNotFoundError) -> bool:
    return (e.name or "").split(".")[0] in RL_MODULES


def _needs_rl(args, e: ModuleNotFoundError) -> int:
    print(f"gasswarm {args.command}: needs the 'rl' extra ({e.name} is not installed): "
          "pip install 'gasswarm[rl]' (for torch, first the build for your machine, e.g. the CPU one: "
          "pip install torch --index-url https://download.pytorch.org/whl/cpu)", file=sys.stderr)
    return 2

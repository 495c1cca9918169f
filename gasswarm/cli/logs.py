"""`gasswarm report` and `replay`: what a flown run left behind, as plots or played back to a GCS."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gasswarm.config import ConfigError


def add_parsers(sub) -> None:
    rep = sub.add_parser("report", help="plots of a flown run (PNGs and one HTML page) from its logs")
    rep.add_argument("run_dir", type=Path, help="a run directory, as `gasswarm fly` writes under output.dir")
    rep.add_argument("--out", type=Path, default=None, help="where to write (default RUN_DIR/report)")
    rep.add_argument("--json", action="store_true")
    rep.set_defaults(run=_report)
    rp = sub.add_parser("replay", help="play a run's .tlog files back to a GCS (QGroundControl, MAVProxy)")
    rp.add_argument("run_dir", type=Path, help="a run directory, or one .tlog")
    rp.add_argument("--to", default="udpout:127.0.0.1:14550",
                    help="pymavlink connection string of the GCS (default %(default)s)")
    rp.add_argument("--speed", type=float, default=1.0, help="times the logged pace (default 1)")
    rp.add_argument("--with-commands", action="store_true",
                    help="also send what is not telemetry: the bridge's and the ground stations' messages, and "
                         "anything addressed to a vehicle (setpoints, commands); never towards live vehicles")
    rp.add_argument("--check-s", type=float, default=2.0,
                    help="seconds to listen first for a live vehicle among those replayed (default %(default)s)")
    rp.set_defaults(run=_replay)


def _report(args: argparse.Namespace) -> int:
    from gasswarm.experiments.run_report import write_report

    result = write_report(args.run_dir, args.out)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"report: {result['html']}")
        print(f"closest approach of each pair (m): {result['closest_approach_m']}")
        print(f"worst gap between setpoints (s): {result['worst_setpoint_gap_s']}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from gasswarm.mavlink.tlog import ReplayRefused, replay

    path = Path(args.run_dir)
    tlogs = [path] if path.suffix == ".tlog" and path.is_file() else sorted(path.glob("*.tlog"))
    if not tlogs:
        raise ConfigError(f"replay: no .tlog at {str(path)!r} (a run directory holds one per vehicle when "
                          f"output.tlog is true)")
    if not args.speed > 0:
        raise ConfigError(f"replay --speed {args.speed!r}: must be greater than 0")
    if not args.check_s >= 0:
        raise ConfigError(f"replay --check-s {args.check_s!r}: must be 0 or more seconds")
    from gasswarm.bridge.link.settings import LinkSettings

    try:
        replay(tlogs, args.to, args.speed, skip_sysids=(LinkSettings().gcs_sysid,),  # the bridge flew as this sysid
               with_commands=args.with_commands, check_s=args.check_s)
    except ReplayRefused as e:
        raise ConfigError(str(e)) from None
    except OSError as e:  # pymavlink read a --to it could not open as a serial port or socket
        raise ConfigError(f"replay --to {args.to!r}: cannot open it ({e}); a GCS listening on UDP is "
                          f"udpout:HOST:PORT") from None
    return 0

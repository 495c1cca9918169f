"""`gasswarm mock-autopilot`: serve simulated vehicles over MAVLink on loopback (the runner
starts it as its own process; a user can too, for a GCS or a second bridge)."""

from __future__ import annotations

import argparse
import json
import signal
import sys

from gasswarm.cli.args import pair
from gasswarm.cli.model_flags import add_model_flags, json_flag, model_from_flags
from gasswarm.config import ConfigError
from gasswarm.autopilots.link_faults import LinkFaults
from gasswarm.autopilots.mock.options import MockOptions

FAULT_FLAGS = {"prefix": "fault-", "clashes": ("vehicles", "seed")}  # they would clash with the mock's own flags


def add_parsers(sub) -> None:
    m = sub.add_parser("mock-autopilot", help="serve simulated vehicles over MAVLink on loopback")
    m.add_argument("--vehicles", type=int, default=1)
    add_model_flags(m, MockOptions, "options", skip=("faults",))
    m.add_argument("--origin", type=lambda t: pair(t, 3, "--origin"), default=None, help="LAT,LON,ALT_AMSL")
    m.add_argument("--spawn", type=lambda t: pair(t, 2, "--spawn"), action="append", default=[],
                   help="NORTH,EAST spawn point in metres from the origin, once per vehicle")
    m.add_argument("--sysids", default=None, help="comma-separated sysids (default 1..N)")
    m.add_argument("--signing-keys", default=None, metavar="SYSID:HEX64,...",
                   help="MAVLink 2 signing per vehicle: sign all, reject unsigned input")
    add_model_flags(m, LinkFaults, "faults", "fault injection (sim seconds; timed faults count from the vehicle's "
                    "arming)", **FAULT_FLAGS)
    m.set_defaults(run=run)


def options_from_args(args: argparse.Namespace) -> MockOptions:
    """The MockOptions the flags give (`--options-json`, then each flag; the fault flags over its
    `faults`)."""
    faults = model_from_flags(args, LinkFaults, "faults", base=json_flag(args, "options").get("faults"), **FAULT_FLAGS)
    return model_from_flags(args, MockOptions, "options", skip=("faults",), over={"faults": faults.model_dump()})


def run(args: argparse.Namespace) -> int:
    from gasswarm.core.local_frame import LocalFrame
    from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN, MockAutopilot

    origin = LocalFrame(*args.origin) if args.origin else DEFAULT_ORIGIN
    try:
        sysids = [int(x) for x in args.sysids.split(",")] if args.sysids else None
        options = options_from_args(args)
        mock = MockAutopilot(args.vehicles, options, origin, [tuple(s) for s in args.spawn] or None, sysids,
                             signing_keys=signing_keys(args.signing_keys))
    except OSError as e:
        print(f"gasswarm mock-autopilot: cannot open its sockets: {e}", file=sys.stderr)
        return 1
    except (ConfigError, ValueError) as e:
        print(f"gasswarm mock-autopilot: {e}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: mock.stop_soon())
    ready = {"flavour": options.flavour, "speedup": options.speedup,
             "vehicles": [{"sysid": p.sysid, "connection": p.connection} for p in mock.ports]}
    print("READY " + json.dumps(ready), flush=True)
    try:
        mock.run()
    except KeyboardInterrupt:
        pass
    print("STATS " + json.dumps(mock.stats()), flush=True)  # for fault campaigns and benchmarks
    return 0


def signing_keys(text: str | None) -> dict[int, bytes] | None:
    """'SYSID:HEX64,...' -> {sysid: key}."""
    if not text:
        return None
    from gasswarm.mavlink.dialect import signing_key

    keys = {}
    for item in text.split(","):
        sysid, _, key_hex = item.partition(":")
        if not sysid.strip().isdigit():
            raise ValueError(f"--signing-keys: expected SYSID:HEX64, got {item!r}")
        keys[int(sysid)] = signing_key(key_hex.strip())
    return keys

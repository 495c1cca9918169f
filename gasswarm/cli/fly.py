"""`gasswarm fly`, `demo`, `examples` and `sitl up`: flying a scenario, and what it flies on."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from gasswarm.cli.args import interrupt
from gasswarm.config import ConfigError, ScenarioConfig, load_scenario, parse_scenario, read_yaml


def add_parsers(sub) -> None:
    fly = sub.add_parser("fly", help="fly a scenario (YAML) and write its log, plot and summary")
    fly.add_argument("config", type=Path)
    fly.add_argument("--vehicle", metavar="NAME", default=None,
                     help="fly this one vehicle of the swarm (one bridge per drone: the others are the "
                          "vehicles heard on its link, through the router that joins the drones' links)")
    fly.set_defaults(run=lambda args: fly_scenario(args.config, args))
    demo = sub.add_parser("demo", help="fly the shipped demo.yaml: 3 vehicles on the mock autopilot")
    demo.set_defaults(run=_demo)
    for sp in (fly, demo):
        sp.add_argument("--json", action="store_true", help="print a machine-readable summary on stdout")
        sp.add_argument("--no-live", action="store_true", help="no live terminal view")
        sp.add_argument("--out", help="directory for run outputs (default: the config's output.dir)")
        sp.add_argument("--controller", metavar="KIND", default=None,
                        help="fly this controller kind instead of the config's (any of `gasswarm plugins`); the "
                             "config's stopping rule is kept")
        sp.add_argument("--param", metavar="NAME=VALUE", action="append", default=[],
                        help="a parameter of --controller (VALUE read as YAML); repeatable")

    ex = sub.add_parser("examples", help="list the shipped example scenarios, or copy one out to edit")
    ex.add_argument("name", nargs="?", help="an example (demo, sitl_px4, ...); without --to its path is printed")
    ex.add_argument("--to", help="copy it (without NAME: all of them) into this directory")
    ex.set_defaults(run=_examples)

    st = sub.add_parser("sitl", help="real autopilots in software (ArduCopter SITL, PX4 SIH) for a config")
    st_sub = st.add_subparsers(dest="sitl_command", required=True)
    up = st_sub.add_parser("up", help="start the config's SITL instances alone, until Ctrl-C")
    up.add_argument("config", type=Path)
    up.add_argument("--logs", help="directory for the instances' console logs")
    up.set_defaults(run=_sitl_up)


def fly_scenario(config_path: Path, args: argparse.Namespace) -> int:
    from gasswarm.bridge.runner import SwarmRunner

    cfg = load_scenario(config_path) if not args.controller else \
        parse_scenario(with_controller(read_yaml(config_path), args.controller, args.param), config_path)
    if getattr(args, "vehicle", None):
        cfg = one_vehicle(cfg, args.vehicle, config_path)
    live = not args.no_live and sys.stderr.isatty()
    runner = SwarmRunner(cfg, Path(args.out) if args.out else None, live=live)
    # SIGTERM and SIGHUP (terminal gone) land the swarm like Ctrl-C does, instead of leaving the
    # vehicles to their failsafes; SIGINT is set too, since a parent (a background job of a
    # script) may have left it ignored
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, interrupt)
    summary = runner.run()
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print_summary(summary)
    if runner.interrupted:
        return 130
    return 0 if all(v["error"] is None for v in summary["vehicles"]) else 1


def with_controller(data: dict, kind: str, params: list[str]) -> dict:
    """The scenario's mapping with its controller replaced by `kind` and `params` (NAME=VALUE,
    VALUE as YAML); the scenario's stopping rule stays (it is what ends the seek)."""
    import yaml

    given = {}
    for item in params:
        name, eq, value = item.partition("=")
        if not eq or not name:
            raise ConfigError(f"--param {item!r}: write NAME=VALUE, e.g. --param speed_mps=1.5")
        given[name.strip()] = yaml.safe_load(value)
    old = data.get("controller") or {}
    stopping = old.get("stopping") if isinstance(old, dict) else None
    return {**data, "controller": {"kind": kind, **given, **({"stopping": stopping} if stopping else {})}}


def one_vehicle(cfg: ScenarioConfig, name: str, config_path: Path) -> ScenarioConfig:
    """The scenario for one vehicle of its swarm, its run directory named for it (bridges of one
    swarm started in the same second write apart); the others become its peers, with their keys."""
    from gasswarm.config.vehicle import PeerConfig

    names = [v.name for v in cfg.vehicles]
    if name not in names:
        raise ConfigError(f"--vehicle {name!r}: {config_path} has no such vehicle (its vehicles: {', '.join(names)})")
    others = [PeerConfig(name=v.name, sysid=v.sysid, signing=v.signing) for v in cfg.vehicles if v.name != name]
    data = cfg.model_dump()
    data.update(name=f"{cfg.name}-{name}", vehicles=[v.model_dump() for v in cfg.vehicles if v.name == name],
                peers=[p.model_dump() for p in (*cfg.peers, *others)])
    return parse_scenario(data, f"{config_path} --vehicle {name}")  # checked again: its peers' keys too


def _demo(args: argparse.Namespace) -> int:
    from gasswarm.examples import path as example_path

    return fly_scenario(example_path("demo"), args)


def print_summary(summary: dict) -> None:
    print(f"scenario {summary['scenario']}: source at {summary['source_ne_m']} (north, east) m")
    for v in summary["vehicles"]:
        dist = "-" if v["final_distance_m"] is None else f"{v['final_distance_m']:.2f} m"
        print(f"  {v['vehicle']:>8}: {v['outcome']:<13} final distance {dist:>8}, flown {v['path_length_m']:.1f} m "
              f"in {v['time_s']:.1f} s" + (f", {v['closest_to_source_m']:.2f} m from the source at the closest in its seek"
                                            if v.get("closest_to_source_m") is not None else "")
              + (f"  ERROR: {v['error']}" if v["error"] else ""))
        est = v.get("source_estimate")
        if est and v["outcome"] == "source_found":
            n, e = est["position_ne_m"]
            print(f"{'':>10}source estimate N {n:.1f} m, E {e:.1f} m (reading {est['reading']:.1f})")
    score = summary.get("search_score")
    if score:  # the simulator's scoring, for comparing a flight with `gasswarm experiment turbulent`
        eff = "-" if score["path_efficiency"] is None else f"{score['path_efficiency']:.2f}"
        print(f"scored as the simulator scores: {score['vehicle']} first within {score['radius_m']:g} m of the source, "
              f"{score['time_s']:.1f} s into its seek, {score['path_m']:.1f} m flown, path efficiency {eff}")
    sep = summary.get("final_separation_m")
    if sep:
        print(f"closest two at the end: {sep['vehicles'][0]} and {sep['vehicles'][1]}, {sep['distance_m']:.2f} m apart")
    print(f"log:  {summary['flight_log']} ({summary['log_lines']} lines)")
    print(f"plot: {summary['plot']}")
    if summary.get("tlogs"):
        print(f"tlog: {len(summary['tlogs'])} in {summary['run_dir']} (MAVLink in and out); plots and a page of "
              f"them: gasswarm report {summary['run_dir']}")


def _examples(args: argparse.Namespace) -> int:
    from gasswarm import examples

    try:
        if args.to is None and args.name is None:
            for name in examples.names():
                print(f"{name:<22} {examples.summary(name) if name.endswith('.yaml') else 'the CAN protocol (cantools)'}")
            print(f"\n(in {examples.EXAMPLES_DIR}; `gasswarm examples NAME --to DIR` copies one out to edit)")
            return 0
        if args.to is None:
            print(examples.path(args.name))
            return 0
        for p in examples.copy_out(args.name, Path(args.to)):
            print(p)
        return 0
    except examples.ExampleError as e:
        print(f"gasswarm examples: {e}", file=sys.stderr)
        return 2


def _sitl_up(args: argparse.Namespace) -> int:
    """Start the config's SITL instances alone and keep them up until Ctrl-C (for a GCS, or a
    bridge started separately); print where each serves."""
    import time

    cfg = load_scenario(args.config)
    if cfg.autopilot.kind != "sitl":
        raise ConfigError(f"{args.config}: autopilot.kind is {cfg.autopilot.kind!r}; `gasswarm sitl up` needs "
                          "kind: sitl")
    log_dir = Path(args.logs) if args.logs else Path(cfg.output.dir) / f"{cfg.name}-sitl-{time.strftime('%Y%m%d-%H%M%S')}"
    swarm = cfg.sitl_swarm(log_dir)
    signal.signal(signal.SIGTERM, interrupt)
    with swarm:
        ports = swarm.start()
        for v, p in zip(cfg.vehicles, ports):
            print(f"{v.name}: sysid {p['sysid']} on {p['connection']}", flush=True)
        print(f"{cfg.autopilot.flavour} SITL x{len(ports)} up at speed-up {cfg.autopilot.speedup:g}; logs in "
              f"{log_dir}; Ctrl-C stops them", flush=True)
        try:
            while all(swarm.alive(k) for k in range(len(ports))):
                time.sleep(0.5)
            print("gasswarm: a SITL instance exited; stopping the others", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            return 0

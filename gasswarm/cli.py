"""The `gasswarm` command line."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from can import CanError

from gasswarm.bridge.vehicle_link import LinkError
from gasswarm.config import ConfigError, load_scenario
from gasswarm.sim.mock_process import MockProcessError
from gasswarm.sim.sitl_process import SitlError

# modules of the `rl` extra: training and the RL experiments need them, flying does not
RL_MODULES = ("torch", "gymnasium", "pettingzoo", "tensorboard")


def _examples(args) -> int:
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


def _pair(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n:
        raise argparse.ArgumentTypeError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return values


def _fly(config_path: Path, args) -> int:
    from gasswarm.bridge.runner import SwarmRunner

    cfg = load_scenario(config_path)
    live = not args.no_live and sys.stderr.isatty()
    runner = SwarmRunner(cfg, Path(args.out) if args.out else None, live=live)
    # SIGTERM and SIGHUP (terminal gone) land the swarm like Ctrl-C does, instead of leaving the
    # vehicles to their failsafes; SIGINT is set too, since a parent (a background job of a
    # script) may have left it ignored
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _interrupt)
    summary = runner.run()
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_summary(summary)
    if runner.interrupted:
        return 130
    return 0 if all(v["error"] is None for v in summary["vehicles"]) else 1


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _print_summary(summary: dict) -> None:
    print(f"scenario {summary['scenario']}: source at {summary['source_ne_m']} (north, east) m")
    for v in summary["vehicles"]:
        dist = "-" if v["final_distance_m"] is None else f"{v['final_distance_m']:.2f} m"
        print(f"  {v['vehicle']:>8}: {v['outcome']:<13} final distance {dist:>8}, flown {v['path_length_m']:.1f} m "
              f"in {v['time_s']:.1f} s" + (f"  ERROR: {v['error']}" if v["error"] else ""))
        est = v.get("source_estimate")
        if est and v["outcome"] == "source_found":
            n, e = est["position_ne_m"]
            print(f"{'':>10}source estimate N {n:.1f} m, E {e:.1f} m (reading {est['reading']:.1f})")
    sep = summary.get("final_separation_m")
    if sep:
        print(f"closest two at the end: {sep['vehicles'][0]} and {sep['vehicles'][1]}, {sep['distance_m']:.2f} m apart")
    print(f"log:  {summary['flight_log']} ({summary['log_lines']} lines)")
    print(f"plot: {summary['plot']}")


def _sitl_up(args) -> int:
    """Start the config's SITL instances alone and keep them up until Ctrl-C (for a GCS, or a
    bridge started separately); print where each serves."""
    import time

    cfg = load_scenario(args.config)
    if cfg.autopilot.kind != "sitl":
        raise ConfigError(f"{args.config}: autopilot.kind is {cfg.autopilot.kind!r}; `gasswarm sitl up` needs "
                          "kind: sitl")
    frame = cfg.origin.build()
    log_dir = Path(args.logs) if args.logs else Path(cfg.output.dir) / f"{cfg.name}-sitl-{time.strftime('%Y%m%d-%H%M%S')}"
    swarm = cfg.autopilot.build([v.name for v in cfg.vehicles], [v.sysid for v in cfg.vehicles],
                                [frame.to_geodetic(*v.start_ne_m) for v in cfg.vehicles], log_dir)
    signal.signal(signal.SIGTERM, _interrupt)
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


def _mock_autopilot(args) -> int:
    from gasswarm.core.local_frame import LocalFrame
    from gasswarm.sim.mock_autopilot import DEFAULT_ORIGIN, MockAutopilot
    from gasswarm.sim.mock_vehicle import MockVehicleParams

    origin = LocalFrame(*args.origin) if args.origin else DEFAULT_ORIGIN
    sysids = [int(x) for x in args.sysids.split(",")] if args.sysids else None
    try:
        faults = _faults_from_args(args)
        if args.gcs_timeout_s is not None and not args.gcs_timeout_s > 0:
            raise ValueError(f"--gcs-timeout-s must be > 0 (sim seconds), got {args.gcs_timeout_s:g}")
        params = MockVehicleParams(ekf_ready_s=args.ekf_ready_s, gcs_failsafe=args.gcs_failsafe,
                                   gcs_timeout_s=args.gcs_timeout_s, response=args.response)
        mock = MockAutopilot(args.vehicles, args.flavour, args.speedup, args.transport, args.base_port, origin,
                             [tuple(s) for s in args.spawn] or None, params,
                             sysids, faults=faults, signing_keys=_signing_keys(args.signing_keys))
    except OSError as e:
        print(f"gasswarm mock-autopilot: cannot open its sockets: {e}", file=sys.stderr)
        return 1
    except ConfigError as e:
        print(f"gasswarm mock-autopilot: {e}", file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"gasswarm mock-autopilot: {e}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: mock.stop_soon())
    ready = {"flavour": args.flavour, "speedup": args.speedup,
             "vehicles": [{"sysid": p.sysid, "connection": p.connection} for p in mock.ports]}
    print("READY " + json.dumps(ready), flush=True)
    try:
        mock.run()
    except KeyboardInterrupt:
        pass
    print("STATS " + json.dumps(mock.stats()), flush=True)  # for fault campaigns and benchmarks
    return 0


def _signing_keys(text: str | None) -> dict[int, bytes] | None:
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


def _add_fault_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per LinkFaults field (--loss-pct 20, --link-drop-at-s 10, --deny-commands A,B)."""
    from gasswarm.sim.link_faults import LinkFaults

    g = parser.add_argument_group("fault injection (sim seconds; timed faults count from the vehicle's arming)")
    for name, field in LinkFaults.model_fields.items():
        g.add_argument(_fault_flag(name), dest=f"fault_{name}", default=None, metavar="V",
                       help=f"default {field.default!r}")
    g.add_argument("--faults-json", default=None, help="all of them as one JSON object")


def _fault_flag(name: str) -> str:
    # 'vehicles' and 'seed' would clash with the mock's own flags
    return "--" + ("fault-" if name in ("vehicles", "seed") else "") + name.replace("_", "-")


def _faults_from_args(args):
    from pydantic import ValidationError

    from gasswarm.config import format_validation_error
    from gasswarm.sim.link_faults import LinkFaults

    data = json.loads(args.faults_json) if args.faults_json else {}
    for name, field in LinkFaults.model_fields.items():
        value = getattr(args, f"fault_{name}")
        if value is not None:
            data[name] = [x for x in value.split(",") if x] if "tuple" in str(field.annotation) else value
    try:
        return LinkFaults.model_validate(data)
    except ValidationError as e:
        text = format_validation_error(Path("command line"), e)
        for name in LinkFaults.model_fields:
            text = text.replace(f"\n  {name}:", f"\n  {_fault_flag(name)}:")
        raise ConfigError(text) from None


def _experiment_sensors(args) -> int:
    import time

    from gasswarm.experiments import sensor_count as sc

    try:
        settings = sc.Settings(counts=tuple(int(x) for x in args.counts.split(",")), episodes=args.episodes,
                               steps=args.steps, radius_m=args.radius_m, noise_sigma=args.noise_sigma,
                               speed_mps=args.speed_mps, beta=args.beta, seed=args.seed,
                               controllers=tuple(args.controllers.split(",")))
    except ValueError as e:
        print(f"gasswarm experiment sensors: {e}", file=sys.stderr)
        return 2
    say = (lambda *a: None) if args.json else (lambda text: print(text, file=sys.stderr, flush=True))
    rows = sc.run(settings, progress=lambda r: say(f"  {r.controller:>16} N={r.sensors:<4} mean {r.mean_m:7.2f} m"))
    sweep_rows = None
    if args.sweep:
        say("sweep (vector-sum):")
        sweep_rows = sc.sweep(settings, progress=lambda r: say(f"  {r['parameter']} = {r['value']:g}: {r}"))
    out = Path(args.out) if args.out else Path("runs") / f"experiment-sensors-{time.strftime('%Y%m%d-%H%M%S')}"
    files = sc.write_outputs(rows, settings, out, sweep_rows)
    if args.json:
        print(json.dumps({"settings": sc.asdict(settings), "rows": [r.public() for r in rows],
                          "sweep": sweep_rows, "files": files}, indent=2))
    else:
        print(sc.markdown_table(rows))
        if sweep_rows:
            print()
            print(sc.sweep_table(sweep_rows))
        print(f"\nwrote {files['csv']}, {files['markdown']}, {files['plot']}")
    return 0


def _train(args) -> int:
    from gasswarm.config import load_model
    from gasswarm.controllers.reinforce import TrainArgs, train

    targs = load_model(args.config, TrainArgs)
    updates = {k: v for k, v in (("total_episodes", args.episodes), ("seed", args.seed), ("out_dir", args.out))
               if v is not None}
    targs = targs.model_copy(update=updates)
    summary = train(targs, progress=not args.no_progress and sys.stderr.isatty())
    print(json.dumps(summary, indent=2) if args.json else
          f"trained {summary['episodes']} episodes in {summary['seconds']} s "
          f"({summary['episodes_per_s']} episodes/s); policy: {summary['policy']}")
    return 0


def _evaluate(args) -> int:
    from gasswarm.experiments.evaluate import evaluate, plot_trajectories
    from gasswarm.sim.gas_world import WorldConfig

    try:
        world = WorldConfig(n_robots=args.robots, n_obstacles=args.obstacles, mu_noise=args.mu_noise,
                            formation=args.formation)
        ev = evaluate(args.controller, world, args.episodes, args.seed, keep_trajectories=6 if args.plot else 0,
                      sample=not args.greedy)
    except ValueError as e:
        print(f"gasswarm evaluate: {e}", file=sys.stderr)
        return 2
    result = ev.public()
    if args.plot:
        result["plot"] = str(plot_trajectories(ev, Path(args.plot), f"{args.controller}: {args.robots} robot(s), "
                                                                      f"{args.obstacles} obstacles"))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k:>34}: {v}")
    return 0


def _experiment_rl(args) -> int:
    from gasswarm.experiments import rl

    result = rl.run(args.experiment, args.episodes, args.eval_episodes, args.seed, Path(args.out) if args.out else None,
                    progress=False, log=lambda m: print(m, file=sys.stderr, flush=True))
    print(json.dumps(result, indent=2) if args.json else (Path(result["out"]) / "results.md").read_text()
          + f"\nplots in {result['out']}")
    return 0


def _dropouts(args):
    from gasswarm.sim.can_board import SensorDropout

    if not args.drop:
        return ()
    return (SensorDropout(tuple(int(x) for x in args.drop.split(",")), args.drop_at, args.drop_for),)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gasswarm", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    fly = sub.add_parser("fly", help="fly a scenario (YAML) and write its log, plot and summary")
    fly.add_argument("config", type=Path)
    demo = sub.add_parser("demo", help="fly the shipped demo.yaml: 3 vehicles on the mock autopilot")
    for sp in (fly, demo):
        sp.add_argument("--json", action="store_true", help="print a machine-readable summary on stdout")
        sp.add_argument("--no-live", action="store_true", help="no live terminal view")
        sp.add_argument("--out", help="directory for run outputs (default: the config's output.dir)")

    exp = sub.add_parser("experiment", help="reproduce an experiment of the paper")
    exp_sub = exp.add_subparsers(dest="experiment", required=True)
    sens = exp_sub.add_parser("sensors", help="Sect. 4.1: remaining distance by number of sensors (Fig. 5)")
    sens.add_argument("--counts", default="3,10,30,100,300,500", help="sensor counts, comma-separated")
    sens.add_argument("--episodes", type=int, default=200)
    sens.add_argument("--steps", type=int, default=100, help="steps per episode (the paper does not say)")
    sens.add_argument("--radius-m", type=float, default=0.025, help="frame radius (the paper does not say)")
    sens.add_argument("--noise-sigma", type=float, default=2.0)
    sens.add_argument("--speed-mps", type=float, default=1.0, help="metres per step")
    sens.add_argument("--beta", type=float, default=55.0,
                      help="Eq. 2 beta (m); alpha and gamma refit for 1000 at the source, 100 at 50 m")
    sens.add_argument("--controllers", default="vector_sum,source_estimator")
    sens.add_argument("--seed", type=int, default=0)
    sens.add_argument("--sweep", action="store_true", help="also show how vector-sum moves with radius, steps, beta")
    sens.add_argument("--out", help="output directory (default runs/experiment-sensors-<time>)")
    sens.add_argument("--json", action="store_true")
    for name, text in (("rl-formation", "Fig. 6: uniform vs random sensor formation"),
                       ("rl-noise", "Fig. 7: mu_noise 0 .. 1.0"), ("rl-obstacles", "Fig. 8-9: 20 obstacles vs none"),
                       ("rl-swarm", "Fig. 10-11: 20 and 30 robots sharing one policy")):
        e = exp_sub.add_parser(name, help=text)
        e.add_argument("--episodes", type=int, default=10_000, help="training budget per variant")
        e.add_argument("--eval-episodes", type=int, default=1000)
        e.add_argument("--seed", type=int, default=1)
        e.add_argument("--out", default=None)
        e.add_argument("--json", action="store_true")

    tr = sub.add_parser("train", help="train the REINFORCE policy (paper Sect. 3.2) from a YAML config")
    tr.add_argument("config", type=Path)
    tr.add_argument("--episodes", type=int, default=None, help="override total_episodes")
    tr.add_argument("--seed", type=int, default=None)
    tr.add_argument("--out", default=None, help="override out_dir")
    tr.add_argument("--no-progress", action="store_true")
    tr.add_argument("--json", action="store_true")
    ev = sub.add_parser("evaluate", help="success rate, collisions, steps and path efficiency on held-out maps")
    ev.add_argument("--controller", default="policy", help="policy | policy:PATH | vector-sum | source-estimator")
    ev.add_argument("--episodes", type=int, default=1000)
    ev.add_argument("--robots", type=int, default=1)
    ev.add_argument("--obstacles", type=int, default=0)
    ev.add_argument("--mu-noise", type=float, default=0.0)
    ev.add_argument("--formation", choices=("uniform", "random"), default="uniform")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--greedy", action="store_true", help="the policy's most likely action instead of sampling")
    ev.add_argument("--plot", help="write trajectory plots (PNG) of the first episodes here")
    ev.add_argument("--json", action="store_true")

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

    ex = sub.add_parser("examples", help="list the shipped example scenarios, or copy one out to edit")
    ex.add_argument("name", nargs="?", help="an example (demo, sitl_px4, ...); without --to its path is printed")
    ex.add_argument("--to", help="copy it (without NAME: all of them) into this directory")

    st = sub.add_parser("sitl", help="real autopilots in software (ArduCopter SITL, PX4 SIH) for a config")
    st_sub = st.add_subparsers(dest="sitl_command", required=True)
    up = st_sub.add_parser("up", help="start the config's SITL instances alone, until Ctrl-C")
    up.add_argument("config", type=Path)
    up.add_argument("--logs", help="directory for the instances' console logs")

    m = sub.add_parser("mock-autopilot", help="serve simulated vehicles over MAVLink on loopback")
    m.add_argument("--vehicles", type=int, default=1)
    m.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot")
    m.add_argument("--speedup", type=float, default=1.0)
    m.add_argument("--transport", choices=("tcp", "udp"), default=None,
                   help="default: tcp for ardupilot (5760 + 10 i), udp for px4 (to 14540 + i)")
    m.add_argument("--base-port", type=int, default=None)
    m.add_argument("--ekf-ready-s", type=float, default=5.0, help="arming refused until then (sim s)")
    m.add_argument("--gcs-failsafe", choices=("default", "off", "rtl", "land"), default="default",
                   help="GCS failsafe (FS_GCS_ENABLE / NAV_DLL_ACT) when the GCS heartbeat stops in flight; "
                        "default: as shipped, off on ArduPilot, rtl on PX4")
    m.add_argument("--response", choices=("ideal", "sitl"), default="ideal",
                   help="how vehicles answer a velocity setpoint: ideally, or as the flavour's SITL (fitted)")
    m.add_argument("--gcs-timeout-s", type=float, default=None,
                   help="GCS heartbeat silence that trips it (sim s; default FS_GCS_TIMEOUT 5 / COM_DL_LOSS_T 10)")
    m.add_argument("--origin", type=lambda t: _pair(t, 3, "--origin"), default=None, help="LAT,LON,ALT_AMSL")
    m.add_argument("--spawn", type=lambda t: _pair(t, 2, "--spawn"), action="append", default=[],
                   help="NORTH,EAST spawn point in metres from the origin, once per vehicle")
    m.add_argument("--sysids", default=None, help="comma-separated sysids (default 1..N)")
    m.add_argument("--signing-keys", default=None, metavar="SYSID:HEX64,...",
                   help="MAVLink 2 signing per vehicle: sign all, reject unsigned input")
    _add_fault_flags(m)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "fly":
            return _fly(args.config, args)
        if args.command == "demo":
            from gasswarm.examples import path as example_path

            return _fly(example_path("demo"), args)
        if args.command == "examples":
            return _examples(args)
        if args.command == "mock-autopilot":
            return _mock_autopilot(args)
        if args.command == "sitl":
            return _sitl_up(args)
        if args.command == "experiment" and args.experiment == "sensors":
            return _experiment_sensors(args)
        if args.command == "experiment":
            return _experiment_rl(args)
        if args.command == "train":
            return _train(args)
        if args.command == "evaluate":
            return _evaluate(args)
        if args.command in ("can-bench", "can-sim"):
            from gasswarm.bridge import can_tools

            cfg = load_scenario(args.config)
            if args.command == "can-bench":
                live = not args.no_live and not args.json and sys.stderr.isatty()
                return can_tools.bench(cfg, args.record, args.duration, live, args.json)
            return can_tools.simulate(cfg, _dropouts(args), args.duration)
    except ConfigError as e:
        print(f"gasswarm: {e}", file=sys.stderr)
        return 2
    except (LinkError, MockProcessError, SitlError, CanError) as e:
        print(f"gasswarm: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("gasswarm: interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as e:
        if (e.name or "").split(".")[0] not in RL_MODULES:
            raise
        print(f"gasswarm {args.command}: needs the 'rl' extra ({e.name} is not installed): "
              "pip install 'gasswarm[rl]' (for torch, first the build for your machine, e.g. the CPU one: "
              "pip install torch --index-url https://download.pytorch.org/whl/cpu)", file=sys.stderr)
        return 2
    return 2

"""`gasswarm experiment`, `train` and `evaluate`: the paper's experiments and the RL system."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gasswarm.cli.args import add_executor_args, executor_from_args, task_progress
from gasswarm.config import controller_registry


def add_parsers(sub) -> None:
    exp = sub.add_parser("experiment", help="reproduce an experiment of the paper")
    exp_sub = exp.add_subparsers(dest="experiment", required=True)
    sens = exp_sub.add_parser("sensors", help="Sect. 4.1: remaining distance by number of sensors (Fig. 5)")
    # the defaults are the experiment's own (sensor_count.Settings), shown in the help
    from gasswarm.experiments.sensor_count import Settings

    d = Settings()
    for flag, kind, text in (("--counts", str, "sensor counts, comma-separated"), ("--episodes", int, ""),
                             ("--steps", int, "steps per episode (the paper does not say)"),
                             ("--radius-m", float, "frame radius (the paper does not say)"),
                             ("--noise-sigma", float, ""), ("--speed-mps", float, "metres per step"),
                             ("--beta", float, "Eq. 2 beta (m); alpha and gamma refit for 1000 at the source, "
                                               "100 at 50 m"),
                             ("--controllers", str, ""), ("--seed", int, "")):
        default = getattr(d, flag[2:].replace("-", "_"))
        shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
        sens.add_argument(flag, type=kind, default=None, help=f"{text + '; ' if text else ''}default {shown}")
    sens.add_argument("--sweep", action="store_true", help="also show how the paper's row (Eq. 1) moves with radius, steps, beta")
    sens.add_argument("--out", help="output directory (default runs/experiment-sensors-<time>)")
    sens.add_argument("--json", action="store_true")
    add_executor_args(sens)
    sens.set_defaults(run=_experiment_sensors)
    for name, text, budget in (
            ("rl-formation", "Fig. 6: uniform, random per run, random per episode (3 seeds)", 10_000),
            ("rl-noise", "Fig. 7: mu_noise 0 .. 1.0", 10_000), ("rl-obstacles", "Fig. 8-9: 20 obstacles vs none", 10_000),
            ("rl-swarm", "Fig. 10-11: 20 and 30 robots sharing one policy", 10_000),
            ("rl-ppo", "PPO beside REINFORCE: the same worlds and budget", 10_000),
            ("rl-safety", "the shield and a richer observation, measured apart (train_shielded/rich.yaml)", 30_000)):
        e = exp_sub.add_parser(name, help=text)
        e.add_argument("--episodes", type=int, default=budget, help=f"training budget per run (default {budget})")
        e.add_argument("--eval-episodes", type=int, default=1000, help="held-out maps per setting (default 1000)")
        e.add_argument("--seeds", default=None, help="comma-separated training seeds (default the experiment's)")
        e.add_argument("--out", default=None)
        e.add_argument("--json", action="store_true")
        add_executor_args(e)
        e.set_defaults(run=_experiment_rl)

    tu = exp_sub.add_parser("turbulent", help="turbulent puff plumes, 3 robots, scored as SniffySquad "
                                              "(success within 0.5 m, path efficiency)")
    tu.add_argument("--runs", type=int, default=50, help="runs per setting and controller (default 50)")
    tu.add_argument("--settings", default=None, help="comma-separated setting names (default all; see --list)")
    tu.add_argument("--controllers", default=None, help="comma-separated (default all; see --list)")
    tu.add_argument("--seed", type=int, default=0)
    tu.add_argument("--list", action="store_true", help="print the settings and controllers and stop")
    tu.add_argument("--until", choices=("arrival", "declared"), default="arrival",
                    help="arrival (default): a run ends when a robot comes within 0.5 m of the source "
                         "(SniffySquad's score); declared: when a robot declares the source itself, as the "
                         "bridge's vehicles end their seeks (controllers that declare it: swarm_belief; no plots)")
    tu.add_argument("--no-plots", action="store_true")
    tu.add_argument("--out", default=None, help="output directory (default runs/experiment-turbulent-<time>)")
    tu.add_argument("--json", action="store_true")
    add_executor_args(tu)
    tu.set_defaults(run=_experiment_turbulent)

    tr = sub.add_parser("train", help="train the REINFORCE policy (paper Sect. 3.2) from a YAML config")
    tr.add_argument("config", type=Path)
    tr.add_argument("--episodes", type=int, default=None, help="override total_episodes")
    tr.add_argument("--seed", type=int, default=None)
    tr.add_argument("--out", default=None, help="override out_dir")
    tr.add_argument("--no-progress", action="store_true")
    tr.add_argument("--json", action="store_true")
    tr.set_defaults(run=_train)
    sw = sub.add_parser("sweep", help="train a grid or a search of training configs on Ray Tune "
                                      "(pip install 'gasswarm[cluster]')")
    sw.add_argument("config", type=Path, help="a sweep YAML (configs/sweep_demo.yaml shows every field)")
    sw.add_argument("--out", default=None, help="output directory (default runs/sweep-<time>)")
    sw.add_argument("--jobs", type=int, default=None, help="CPUs of the Ray started here (default all)")
    sw.add_argument("--ray-address", default=None, help="auto, HOST:PORT or ray://HOST:PORT (default: a Ray here, "
                                                        "on loopback)")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar (there is none off a terminal)")
    sw.add_argument("--json", action="store_true")
    sw.set_defaults(run=_sweep)
    ev = sub.add_parser("evaluate", help="success rate, collisions, steps and path efficiency on held-out maps")
    ev.add_argument("--controller", default="policy",
                    help="policy | policy:PATH | vector_sum | source_estimator (the registry's names)")
    ev.add_argument("--episodes", type=int, default=1000)
    ev.add_argument("--robots", type=int, default=1)
    ev.add_argument("--obstacles", type=int, default=0)
    ev.add_argument("--mu-noise", type=float, default=0.0)
    ev.add_argument("--formation", choices=("uniform", "random"), default="uniform")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--seeds", default=None, help="comma-separated: one set of held-out maps per seed, each a task "
                                                  "(--jobs, --cluster ray); every seed's figures and their mean")
    ev.add_argument("--greedy", action="store_true", help="the policy's most likely action instead of sampling")
    ev.add_argument("--shield", action=argparse.BooleanOptionalAction, default=None,
                    help="mask the policy's actions that could collide (rl/shield.py); default: as the "
                         "policy was trained (the shipped one: with)")
    ev.add_argument("--plot", help="write trajectory plots (PNG) of the first episodes here")
    ev.add_argument("--json", action="store_true")
    add_executor_args(ev)
    ev.set_defaults(run=_evaluate)


def one_at_a_time(controllers, quiet: bool) -> None:
    """Say which controllers the simulator flies one robot at a time (no decide_batch)."""
    for name in controllers:
        if not controller_registry.is_batched(name) and not quiet:
            print(f"{name}: no decide_batch, so the simulator flies it one robot at a time (slower, the same "
                  "decisions)", file=sys.stderr)


def executor_line(summary: dict) -> str:
    where = f" at {summary['address']}" if summary.get("address") else ""
    return (f"{summary['tasks']} tasks on {summary['backend']}{where} ({summary['workers']} workers) in "
            f"{summary['seconds']:.1f} s, {summary['retried']} retried")


def _experiment_sensors(args) -> int:
    import time

    from gasswarm.experiments import sensor_count as sc

    try:
        given = {name: getattr(args, name) for name in ("episodes", "steps", "radius_m", "noise_sigma", "speed_mps",
                                                         "beta", "seed") if getattr(args, name) is not None}
        if args.counts is not None:
            given["counts"] = tuple(int(x) for x in args.counts.split(","))
        if args.controllers is not None:
            given["controllers"] = tuple(args.controllers.split(","))
        settings = sc.Settings(**given)
    except ValueError as e:
        print(f"gasswarm experiment sensors: {e}", file=sys.stderr)
        return 2
    say = (lambda *a: None) if args.json else (lambda text: print(text, file=sys.stderr, flush=True))
    one_at_a_time(settings.controllers, args.json)
    executor = executor_from_args(args, "gasswarm experiment sensors")
    if executor is None:
        return 2
    with executor, task_progress(args, "sensors") as bar:
        rows = sc.run(settings, progress=lambda r: say(f"  {r.controller:>16} N={r.sensors:<4} mean {r.mean_m:7.2f} m"),
                      executor=executor, listener=bar)
        sweep_rows = None
        if args.sweep:
            say("sweep (vector_sum, Eq. 1):")
            sweep_rows = sc.sweep(settings, progress=lambda r: say(f"  {r['parameter']} = {r['value']:g}: {r}"),
                                  executor=executor)
    print(executor_line(executor.summary()), file=sys.stderr)  # not in the JSON: it is the same on every backend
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


def _experiment_rl(args) -> int:
    from gasswarm.experiments import rl

    try:
        seeds = tuple(int(x) for x in args.seeds.split(",")) if args.seeds else None
    except ValueError:
        print(f"gasswarm experiment {args.experiment}: --seeds must be comma-separated integers, got {args.seeds!r}",
              file=sys.stderr)
        return 2
    if min(args.episodes, args.eval_episodes) < 1:
        print(f"gasswarm experiment {args.experiment}: --episodes and --eval-episodes must be >= 1, got "
              f"{args.episodes} and {args.eval_episodes}", file=sys.stderr)
        return 2
    executor = executor_from_args(args, f"gasswarm experiment {args.experiment}")
    if executor is None:
        return 2
    with executor, task_progress(args, args.experiment) as bar:
        result = rl.run(args.experiment, args.episodes, args.eval_episodes, seeds, Path(args.out) if args.out else None,
                        log=lambda m: print(m, file=sys.stderr, flush=True), executor=executor, listener=bar)
    print(executor_line(executor.summary()), file=sys.stderr)
    print(json.dumps(result, indent=2) if args.json else rl.markdown(result) + f"\nplots in {result['out']}")
    return 0


def setting_names(given: str, known) -> list[str]:
    """--settings split at its commas, rejoining the pieces of a name that has one ("walls, no
    avoidance"): the longest known name at each place, else the piece alone (reported unknown)."""
    pieces, out, k = [p.strip() for p in given.split(",")], [], 0
    while k < len(pieces):
        for j in range(len(pieces), k, -1):
            name = ", ".join(pieces[k:j])
            if name in known or j == k + 1:
                out.append(name)
                k = j
                break
    return out


def _experiment_turbulent(args) -> int:
    import dataclasses
    import time

    from gasswarm.experiments import turbulent as tb

    by_name = {s.name: s for s in tb.SETTINGS}
    if args.list:
        print("settings:\n  " + "\n  ".join(by_name) + "\ncontrollers (default):\n  " + "\n  ".join(tb.CONTROLLERS)
              + "\nany registered kind (gasswarm plugins):\n  " + "\n  ".join(controller_registry.names()))
        return 0
    settings = list(by_name.values())
    if args.settings:
        wanted = setting_names(args.settings, by_name)
        unknown = [n for n in wanted if n not in by_name]
        if unknown:
            print(f"gasswarm experiment turbulent: --settings {','.join(unknown)!r} unknown; one of: "
                  f"{', '.join(by_name)}", file=sys.stderr)
            return 2
        settings = [by_name[n] for n in wanted]
    controllers = tb.CONTROLLERS if not args.controllers else tuple(c.strip() for c in args.controllers.split(","))
    unknown = [c for c in controllers if c not in controller_registry.names()]
    if unknown or args.runs < 1:
        what = f"--controllers {','.join(unknown)!r} unknown; one of: {', '.join(controller_registry.names())}" \
            if unknown \
            else f"--runs must be >= 1, got {args.runs}"
        print(f"gasswarm experiment turbulent: {what}", file=sys.stderr)
        return 2
    declared = args.until == "declared"
    try:
        tb.check_until(args.until, controllers)
    except ValueError as e:
        print(f"gasswarm experiment turbulent: {e}", file=sys.stderr)
        return 2
    one_at_a_time(controllers, args.json)
    out = Path(args.out or f"runs/experiment-turbulent-{time.strftime('%Y%m%d-%H%M%S')}")
    out.mkdir(parents=True, exist_ok=True)
    progress = None if args.json else (lambda r: print(
        f"{r.setting} / {r.controller}: {100 * (r.declared_rate if declared else r.success_rate):.0f} % in "
        f"{r.seconds:.0f} s", file=sys.stderr, flush=True))
    executor = executor_from_args(args, "gasswarm experiment turbulent")
    if executor is None:
        return 2
    with executor, task_progress(args, "turbulent") as bar:
        results = tb.run(settings, controllers, args.runs, args.seed, progress, executor=executor, listener=bar,
                         until=args.until)
    print(executor_line(executor.summary()), file=sys.stderr)
    text = tb.table_declared(results) if declared else tb.table(results)
    (out / "results.md").write_text(text + "\n")
    rows = [{k: v for k, v in dataclasses.asdict(r).items() if k != "per_run"} for r in results]
    (out / "results.json").write_text(json.dumps(rows, indent=2))
    plots = [] if args.no_plots or declared else [str(tb.plot_tracks(s, controllers, out, args.seed)) for s in settings]
    print(json.dumps({"results": rows, "plots": plots, "out": str(out)}, indent=2) if args.json
          else text + f"\n\nresults and plots in {out}")
    return 0


def _train(args) -> int:
    from gasswarm.config import load_model
    from gasswarm.rl.train import TrainArgs, train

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
    from gasswarm.experiments.evaluate import evaluate, load_controller, plot_trajectories
    from gasswarm.rl.world import WorldConfig

    try:
        shield = args.shield
        if shield is None:
            kind, policy = load_controller(args.controller)
            shield = bool(kind == "policy" and policy.meta.get("shield", False))
        world = WorldConfig(n_robots=args.robots, n_obstacles=args.obstacles, mu_noise=args.mu_noise,
                            formation=args.formation, shield=shield)
        if args.seeds is not None:
            return _evaluate_seeds(args, world)
        ev = evaluate(args.controller, world, args.episodes, args.seed, keep_trajectories=6 if args.plot else 0,
                      sample=not args.greedy)
    except (ValueError, OSError) as e:  # a bad flag, a policy file that is not there
        print(f"gasswarm evaluate: {e}", file=sys.stderr)
        return 2
    result = ev.public() | {"shield": world.shield}
    if args.plot:
        result["plot"] = str(plot_trajectories(ev, Path(args.plot), f"{args.controller}: {args.robots} robot(s), "
                                                                      f"{args.obstacles} obstacles"))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k:>34}: {v}")
    return 0


def _evaluate_seeds(args, world) -> int:
    """`evaluate --seeds`: every seed's held-out maps one task; each seed's figures and the mean."""
    import math

    from gasswarm.experiments.executors import Task
    from gasswarm.experiments.training_tasks import evaluate_task

    try:
        seeds = [int(x) for x in args.seeds.split(",")]
    except ValueError:
        raise ValueError(f"--seeds must be comma-separated integers, got {args.seeds!r}") from None
    controller = args.controller  # a policy file goes to the workers as its bytes: they may not share a disk
    if controller.startswith("policy:"):
        controller = Path(controller.split(":", 1)[1]).read_bytes()
    executor = executor_from_args(args, "gasswarm evaluate")
    if executor is None:
        return 2
    tasks = [Task(f"seed {s}", evaluate_task, (controller, world, args.episodes, 0, s, not args.greedy)) for s in seeds]
    with executor, task_progress(args, "evaluate") as bar:
        evs = executor.map(tasks, bar)
    per_seed = [{"seed": s} | ev.public() | {"controller": args.controller} for s, ev in zip(seeds, evs)]
    numeric = [k for k, v in per_seed[0].items() if isinstance(v, float)]
    mean = {k: round(math.fsum(r[k] for r in per_seed) / len(per_seed), 4) for k in numeric}
    result = {"controller": args.controller, "shield": world.shield, "seeds": seeds, "mean": mean,
              "per_seed": per_seed}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(" | ".join(["seed", *numeric]))
        for r in per_seed:
            print(" | ".join([str(r["seed"]), *(f"{r[k]:.4f}" for k in numeric)]))
        print(" | ".join(["mean", *(f"{mean[k]:.4f}" for k in numeric)]))
    print(executor_line(executor.summary()), file=sys.stderr)
    return 0


def _sweep(args) -> int:
    import time

    from gasswarm.config.loader import ConfigError
    from gasswarm.experiments.executors import ExecutorError
    from gasswarm.experiments.sweep.config import load_sweep

    try:
        cfg, base = load_sweep(args.config)
    except ConfigError as e:
        print(f"gasswarm sweep: {e}", file=sys.stderr)
        return 2
    from gasswarm.experiments.executors import ExecutorChoice

    try:  # the flags as every experiment checks them: --jobs >= 1, and not with --ray-address
        ExecutorChoice(args.jobs, "ray", args.ray_address)
    except ValueError as e:
        print(f"gasswarm sweep: {e}", file=sys.stderr)
        return 2
    from gasswarm.experiments.sweep.tune_run import NoTrialCompleted, run_sweep

    out = Path(args.out or f"runs/sweep-{time.strftime('%Y%m%d-%H%M%S')}")
    try:
        with task_progress(args, "sweep") as bar:
            result = run_sweep(cfg, base, out, args.ray_address, args.jobs, log=lambda m: print(m, file=sys.stderr),
                               listener=bar)
    except NoTrialCompleted as e:  # the sweep ran, and failed: not a mistake in the command
        print(f"gasswarm sweep: {e}", file=sys.stderr)
        return 1
    except ExecutorError as e:
        print(f"gasswarm sweep: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        from gasswarm.experiments.sweep.tune_run import markdown

        print(markdown(result) + f"\nbest policy: {result['best']['policy']}; trials and tables in {result['out']}")
    return 0

"""run_sweep: a SweepConfig's trials on Ray Tune, then the best policy on held-out maps.

Each trial is a normal training run (`gasswarm train`'s directory: config, episodic rewards,
TensorBoard events, checkpoints, policy) under OUT/trials/<trial id>/, reporting its reward over
the last 500 episodes to Tune after every update, so ASHA can stop the weak ones early (their
directories stay, without a final policy). On a cluster of several machines OUT must be a
file system every node writes to (docs/cluster.md)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
from pathlib import Path

from gasswarm.experiments.evaluate import evaluate
from gasswarm.experiments.executors import ExecutorError, TaskCounts
from gasswarm.experiments.executors.ray_cluster import MAX_RETRIES, RayExecutor
from gasswarm.experiments.sweep.config import Space, SweepConfig, with_fields
from gasswarm.rl.run import TrainArgs
from gasswarm.rl.train import train
from gasswarm.rl.world import WorldConfig

METRIC = "reward"  # the windowed episodic reward (last 500 episodes), higher is better


class NoTrialCompleted(ExecutorError):
    """Every trial failed or was stopped early: nothing to evaluate."""


def trial(config: dict, base: dict, trials_dir: str) -> None:
    """One trial, in a Tune worker: train base with config's fields, reporting as it goes. The
    trial's own error (values that do not go together, a bug) is reported as its last result,
    not raised: Tune reruns a raising trial (FailureConfig), and only a lost worker is retried."""
    from ray import tune

    last = {METRIC: -math.inf, "episodes": 0}

    def report(episodes: int, reward: float) -> None:
        last.update({METRIC: reward, "episodes": episodes})
        tune.report(dict(last))

    out = Path(trials_dir) / tune.get_context().get_trial_id()
    try:
        args = TrainArgs.model_validate(with_fields(base, config) | {"out_dir": str(out)})
        summary = train(args, progress=False, log=lambda *a: None, report=report)
    except Exception as e:  # noqa: BLE001 - the trial's own failure, named in the sweep's table
        tune.report(last | {"error": f"{type(e).__name__}: {e}"})
        return
    tune.report({METRIC: summary["final_windowed_reward"], "episodes": summary["episodes"],
                 "policy": summary["policy"], "run_dir": summary["run_dir"]})


def _events(listener, recovered: dict):
    """A Tune callback that counts each trial's reruns after a lost worker (`recovered`, by
    trial id) and tells `listener` (if any) the trials done / running / retried."""
    from ray.tune import Callback

    class TrialEvents(Callback):
        def _counts(self, trials) -> None:
            if listener is not None:
                listener(TaskCounts(len(trials), sum(t.status in ("TERMINATED", "ERROR") for t in trials),
                                    sum(t.status == "RUNNING" for t in trials), sum(recovered.values())))

        def on_trial_recover(self, iteration, trials, trial, **info):
            recovered[trial.trial_id] = recovered.get(trial.trial_id, 0) + 1
            self._counts(trials)

        def on_trial_start(self, iteration, trials, trial, **info):
            self._counts(trials)

        def on_trial_result(self, iteration, trials, trial, result, **info):
            self._counts(trials)

        def on_trial_complete(self, iteration, trials, trial, **info):
            self._counts(trials)

        def on_trial_error(self, iteration, trials, trial, **info):
            self._counts(trials)

    return TrialEvents()


def _space(spec: Space):
    from ray import tune

    values = spec.candidates()
    if spec.kind == "grid":
        return tune.grid_search(values)
    if spec.kind == "choice":
        return tune.choice(values)
    return (tune.uniform if spec.kind == "uniform" else tune.loguniform)(*values)


def run_sweep(cfg: SweepConfig, base: dict, out: Path, address: str | None = None, jobs: int | None = None,
              log=print, listener=None) -> dict:
    """A trial whose worker dies is run again (up to MAX_RETRIES times, from the start: a new run
    directory beside the first), and counted."""
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    executor = RayExecutor(address, jobs)  # joins the cluster (or starts a Ray here, on loopback)
    recovered: dict[str, int] = {}
    try:
        os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # verbose=0 then means silent (the new one draws boxes)
        from ray import tune
        from ray.tune.schedulers import ASHAScheduler
        from ray.tune.search.basic_variant import BasicVariantGenerator

        args = TrainArgs.model_validate(base)
        updates = math.ceil(args.total_episodes / args.batch_episodes)
        scheduler = None
        if cfg.method == "asha":  # + 1: the final report, after the policy is written
            scheduler = ASHAScheduler(time_attr="training_iteration", max_t=updates + 1,
                                      grace_period=min(cfg.asha.grace_updates, updates),
                                      reduction_factor=cfg.asha.reduction_factor)
        tuner = tune.Tuner(
            tune.with_parameters(trial, base=base, trials_dir=str(out / "trials")),
            param_space={k: _space(s) for k, s in cfg.search.items()},
            tune_config=tune.TuneConfig(metric=METRIC, mode="max", scheduler=scheduler, num_samples=cfg.samples,
                                        search_alg=BasicVariantGenerator(random_state=cfg.seed,
                                                                         max_concurrent=cfg.max_concurrent or 0)),
            run_config=tune.RunConfig(name="tune", storage_path=str(out), verbose=0,
                                      failure_config=tune.FailureConfig(max_failures=MAX_RETRIES),
                                      callbacks=[_events(listener, recovered)]))
        log(f"sweep: {cfg.method} over {', '.join(cfg.search)} on {executor.workers} CPUs")
        grid = tuner.fit()
        trials = []
        for r in grid:
            m = r.metrics or {}
            policy = m.get("policy")
            error = str(r.error) if r.error else m.get("error")
            status = "error" if error else "completed" if policy else "stopped early"
            reward = m.get(METRIC)
            trials.append({"params": {k: r.config[k] for k in cfg.search},
                           METRIC: reward if reward is not None and math.isfinite(reward) else None,
                           "episodes": m.get("episodes"), "status": status,
                           "attempts": 1 + recovered.get(m.get("trial_id"), 0) if m.get("trial_id") else None,
                           "run_dir": m.get("run_dir"), "policy": policy, "error": error})
        workers = executor.workers
    finally:
        executor.close()
    finished = [t for t in trials if t["status"] == "completed"]
    if not finished:
        raise NoTrialCompleted(f"no trial of the sweep completed: {[t['error'] or t['status'] for t in trials]}")
    best = max(finished, key=lambda t: t[METRIC])
    (out / "best").mkdir(exist_ok=True)
    policy = out / "best" / "policy.npz"
    shutil.copyfile(best["policy"], policy)
    worlds = [WorldConfig(**w) for w in cfg.evaluate.worlds] or [TrainArgs.model_validate(with_fields(base, best["params"])).world]
    evaluations = [evaluate(f"policy:{policy}", w, cfg.evaluate.episodes, seed=0).public() | {"world": world_label(w)}
                   for w in worlds]
    result = {"method": cfg.method, "trials": trials, "best": best | {"policy": str(policy), "evaluation": evaluations},
              "executor": {"backend": "ray tune", "workers": workers, "trials": len(trials),
                           "retried": sum(recovered.values())}, "out": str(out)}
    (out / "sweep.json").write_text(json.dumps(result, indent=2))
    (out / "sweep.md").write_text(markdown(result))
    return result


def world_label(world: WorldConfig) -> str:
    """The fields where `world` differs from the default world ("default world" if none)."""
    default = WorldConfig()
    changed = [f"{f.name} {getattr(world, f.name)}" for f in dataclasses.fields(world)
               if getattr(world, f.name) != getattr(default, f.name)]
    return ", ".join(changed) or "default world"


def markdown(result: dict) -> str:
    keys = list(result["trials"][0]["params"]) if result["trials"] else []
    lines = [f"# Sweep ({result['method']})", "", "| " + " | ".join(keys) + " | reward (last 500) | episodes | status |",
             "|" + "---|" * (len(keys) + 3)]
    for t in sorted(result["trials"], key=lambda t: -(t[METRIC] if t[METRIC] is not None else -math.inf)):
        reward = "-" if t[METRIC] is None else f"{t[METRIC]:.3f}"
        lines.append("| " + " | ".join(f"{t['params'][k]:.4g}" if isinstance(t['params'][k], float) else str(t['params'][k])
                                       for k in keys) + f" | {reward} | {t['episodes']} | {t['status']} |")
    best = result["best"]
    lines += ["", f"Best: {best['params']} (reward {best[METRIC]:.3f}), policy {best['policy']}.", "",
              "| held-out world | episodes | robots reaching | path efficiency | episodes with a collision |",
              "|---|---|---|---|---|"]
    for e in best["evaluation"]:
        lines.append(f"| {e['world']} | {e['episodes']} | {100 * e['success_rate']:.1f} % | {e['path_efficiency']:.3f} | "
                     f"{100 * e['episodes_with_collision']:.1f} % |")
    return "\n".join(lines) + "\n"

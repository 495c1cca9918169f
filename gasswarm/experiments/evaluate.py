"""Evaluate a controller on a seeded set of held-out maps of the RL world (GasWorld).

Controllers (config/controller_registry.py names): `policy` (the shipped policy), `policy:PATH`,
`vector_sum` (Eq. 1: these robots move at their command at once), `source_estimator`, and any
other registered kind, a plugin's too (given the world's speed_mps if it takes one; one without
decide_batch flies one robot at a time).
The batched controllers of the live bridge fly their own headings at the world's speed; the
policy flies its discrete actions. Held-out: map seeds are drawn from `seed` + 1,000,003, so they
never coincide with a training run's seed stream.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gasswarm.config import controller_registry
from gasswarm.config.base import ConfigError
from gasswarm.config.controller_registry import build_controller
from gasswarm.config.controllers import CalibrationConfig
from gasswarm.controllers.policy import DEFAULT_POLICY, NumpyPolicy
from gasswarm.core.batch import BatchObservation
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.rl.world import GasWorld, WorldConfig

HELD_OUT_OFFSET = 1_000_003


@dataclass
class Evaluation:
    controller: str
    episodes: int
    robots: int
    success_rate: float  # fraction of robots that reached the source
    collisions_per_episode: float  # cancelled moves per episode (all robots)
    episodes_with_collision: float
    episodes_without_robot_collision: float
    steps_to_source: float  # mean over robots that reached it
    path_efficiency: float  # straight line / path flown, robots that reached it
    trajectories: list | None = None

    def public(self) -> dict:
        d = dict(self.__dict__)
        d.pop("trajectories")
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in d.items()}


def load_controller(spec: str):
    """'policy' | 'policy:PATH' | a registered kind -> (name, the policy or None)."""
    if spec == "policy" or spec.startswith("policy:"):
        path = DEFAULT_POLICY if spec == "policy" else Path(spec.split(":", 1)[1])
        return "policy", NumpyPolicy.load(path)
    if spec not in controller_registry.names():
        raise ValueError(f"controller must be policy, policy:PATH or a registered kind "
                         f"({', '.join(controller_registry.names())}), got {spec!r}")
    return spec, None


def evaluate(spec: str, world: WorldConfig, episodes: int = 1000, seed: int = 0, batch: int = 250,
             keep_trajectories: int = 0, sample: bool = True) -> Evaluation:
    """sample: draw the policy's actions from its softmax (as trained; a greedy policy can repeat
    a blocked move forever) rather than taking the most likely one."""
    kind, policy = load_controller(spec)
    if kind == "policy":
        world = world_for_policy(world, policy)
    if kind == "policy" and (policy.meta.get("n_sensors") != world.n_sensors):
        raise ValueError(f"policy was trained with {policy.meta.get('n_sensors')} sensors, the world has "
                         f"{world.n_sensors}")
    rng = np.random.default_rng(seed + HELD_OUT_OFFSET)
    act_rng = np.random.default_rng(seed + 2 * HELD_OUT_OFFSET)
    results = {k: [] for k in ("success", "collisions", "robot_collisions", "steps", "eff")}
    trajectories = []
    done = 0
    while done < episodes:
        n = min(batch, episodes - done)
        w = GasWorld(world, n, rng)
        obs = w.reset()
        ctl = _batched(kind, w)
        for _ in range(world.max_steps):
            if kind == "policy":
                mask = w.action_mask()
                obs, _, _, over = w.step(policy.act(obs, act_rng if sample else None, mask), mask)
            else:
                d = world.calibration.distance(w.sim.concentrations())
                if world.mu_noise > 0:
                    d = d + act_rng.normal(0, world.mu_noise, d.shape)
                values = world.calibration.value(d)
                cmd = ctl.decide_batch(BatchObservation(values, np.ones(values.shape, bool), w.sim.basis_ned(),
                                                        w.sim.pos, 1.0, d))
                obs, _, _, over = w.step_vectors(cmd.vel_ne_mps)
            if over.all():
                break
        m = w.metrics()
        results["success"].append(m["success"])
        results["collisions"].append(m["collisions"].sum(axis=1))
        results["robot_collisions"].append(m["robot_collisions"].sum(axis=1))
        reached = m["success"]
        results["steps"].append(m["steps_to_source"][reached])
        results["eff"].append(m["path_efficiency"][reached])
        if len(trajectories) < keep_trajectories:
            traj = np.stack(w.trajectory)
            for e in range(min(n, keep_trajectories - len(trajectories))):
                trajectories.append({"trajectory": traj[:, e], "source": w.sources[e], "obstacles": w.sim.obstacles[e],
                                     "success": m["success"][e]})
        done += n
    success = np.concatenate(results["success"])
    coll = np.concatenate(results["collisions"])
    rcoll = np.concatenate(results["robot_collisions"])
    steps, eff = np.concatenate(results["steps"]), np.concatenate(results["eff"])
    return Evaluation(spec, episodes, world.n_robots, float(success.mean()), float(coll.mean()),
                      float((coll > 0).mean()), float((rcoll == 0).mean()),
                      float(steps.mean()) if steps.size else float("nan"),
                      float(eff.mean()) if eff.size else float("nan"), trajectories or None)


def world_for_policy(world: WorldConfig, policy) -> WorldConfig:
    """The world with the policy's own observation (scan, neighbours, a fixed formation)."""
    seen = policy.meta.get("observation")
    if not seen:
        return world
    if seen["formation"] != "fixed":
        seen = {k: v for k, v in seen.items() if k not in ("formation", "sensor_angles_deg")}
    else:
        seen = seen | {"sensor_angles_deg": tuple(seen["sensor_angles_deg"])}
    return dataclasses.replace(world, **seen)


def _batched(kind: str, w: GasWorld):
    """The registry's controller, as these robots (moving at their command, 1 s steps) fly it."""
    layout = w.sim.sensors if w.sim.sensors.ndim == 2 else w.sim.sensors[0, 0]
    geometry = SensorGeometry(layout)
    if kind == "vector_sum":
        return build_controller("vector_sum", geometry, speed_mps=w.cfg.speed_mps, allow_unbalanced_geometry=True,
                                lead_s=0.0, turn_speed_frac=1.0, scale_time_s=0.0)
    if kind == "source_estimator":
        return build_controller("source_estimator", geometry, speed_mps=w.cfg.speed_mps,
                                calibration=CalibrationConfig.of(w.cfg.calibration), approach_gain_per_s=1.0 / w.sim.dt_s)
    if kind == "policy":
        return None
    try:  # any other kind with the world's speed, if it takes one (a tracker needs its threshold)
        params = controller_registry.accepted_params(kind, {"speed_mps": w.cfg.speed_mps})
        return controller_registry.build_batch_controller(kind, geometry, **params)
    except ConfigError as e:
        raise ValueError(f"{kind} cannot fly the RL world with its defaults: {e}") from None


def plot_trajectories(ev: Evaluation, path: Path, title: str) -> Path:
    """Fig. 9-11 style: each kept episode's map, obstacles, source and every robot's track."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eps = ev.trajectories or []
    cols = min(3, max(len(eps), 1))
    rows = max(1, int(np.ceil(len(eps) / cols)))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.2 * rows), dpi=100, squeeze=False)
    for ax in axes.flat:
        ax.set_visible(False)
    for ax, ep in zip(axes.flat, eps):
        ax.set_visible(True)
        for n, e, r in ep["obstacles"]:
            if r > 0:
                ax.add_patch(plt.Circle((e, n), r, color="0.6"))
        traj = ep["trajectory"]
        for i in range(traj.shape[1]):
            ax.plot(traj[:, i, 1], traj[:, i, 0], lw=1)
            ax.plot(traj[0, i, 1], traj[0, i, 0], "o", ms=3, color="k")
        ax.plot(ep["source"][1], ep["source"][0], "r*", ms=14)
        ax.set_xlim(0, 50)
        ax.set_ylim(0, 50)
        ax.set_aspect("equal")
        ax.set_title(f"{int(np.sum(ep['success']))}/{traj.shape[1]} reached", fontsize=9)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)

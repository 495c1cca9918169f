"""`gasswarm experiment turbulent`: source seeking in turbulent puff plumes, scored as
SniffySquad (arXiv 2411.06121) scores it: 3 robots, success = a robot within 0.5 m of the
source inside the time limit, path efficiency = shortest path / path flown, 50+ runs a setting.

Every controller flies the same maps and the same plumes (one seed per setting), in the batch
simulator (batchsim/turbulent_world.py); they are the registry's
controllers (config/controller_registry.py), built as a scenario's config builds them.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from gasswarm.config import controller_registry
from gasswarm.controllers.swarm_belief import least_standoff_m
from gasswarm.core.path_metrics import arrival_efficiency
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.batchsim.turbulent_world import TurbulentSetting, TurbulentWorld
from gasswarm.experiments.executors import Executor, Task
from gasswarm.experiments.executors.local import InProcessExecutor

DECLARED_NEAR_M = 1.0  # a declaration this close to the true source is right
HIT_NOISE_MULTIPLE = 10.0  # a hit: a reading this many times its own noise
HIT_THRESHOLD = HIT_NOISE_MULTIPLE * 0.5  # mg/m^3: ten times the sensors' noise (TurbulentSetting.noise_sigma 0.5)
CONTROLLERS = ("vector_sum", "source_estimator", "surge_cast", "infotaxis", "swarm_infotaxis", "swarm_belief")

BASE = TurbulentSetting(name="wind 1.0 m/s")
SETTINGS = (
    BASE,
    replace(BASE, name="wind 0.5 m/s", wind_speed_mps=0.5, meander_sigma_mps=0.2),
    replace(BASE, name="wind 2.0 m/s", wind_speed_mps=2.0, meander_sigma_mps=0.5),
    replace(BASE, name="release 0.3 g/s", emission_rate_gps=0.3),
    replace(BASE, name="walls (chicane)", obstacles=True),
    replace(BASE, name="walls, no avoidance", obstacles=True, wall_slide=False),
    replace(BASE, name="MOX lag (TGS2620)", mox=True, mox_deconvolve=True),
    # the same sensors read as they come, the trackers told of the lag instead (HitDetector's
    # decay test and reading_lag_s): what the MOX setting was before the deconvolution
    replace(BASE, name="MOX lag (raw readings)", mox=True),
    # as configs/turbulent_demo.yaml flies it: the bridge's separation layer keeping 3 m (2 m and
    # the 1 m buffer) between the robots, where the others need only not touch, and 150 s
    replace(BASE, name="as flown (3 m apart, 150 s)", min_separation_m=2.0, time_limit_s=150.0),
    # the same with sitl_px4.yaml's safety: a 2 m buffer (4 m kept), braking at 0.5 m/s^2 after 1.4 s
    replace(BASE, name="as flown on PX4 (4 m apart, 150 s)", min_separation_m=2.0, separation_buffer_m=2.0,
            braking_decel_mps2=0.5, response_time_s=1.4, max_speed_mps=3.0, time_limit_s=150.0),
    # the chicane as configs/turbulent_walls.yaml flies it: the separation layer's 3 m, and 150 s
    # (SniffySquad's robots, which need only not touch, jam at a wall: moves cancelled)
    replace(BASE, name="walls, as flown (3 m apart, 150 s)", obstacles=True, min_separation_m=2.0, time_limit_s=150.0),
)
# a setting flown on another's maps and plumes: the two MOX readings compared run for run; the
# separation as flown against SniffySquad's on the same sources and walls (the starts kept further apart)
SAME_MAPS_AS = {"MOX lag (raw readings)": "MOX lag (TGS2620)", "as flown (3 m apart, 150 s)": "wind 1.0 m/s",
               "as flown on PX4 (4 m apart, 150 s)": "wind 1.0 m/s",
               "walls, as flown (3 m apart, 150 s)": "walls (chicane)"}


def controller_params(name: str, setting: TurbulentSetting) -> dict:
    """The registry's parameters of `name` for this setting: its speed, and for the trackers the
    hit threshold and the room as the search area."""
    speed = {"speed_mps": setting.speed_mps}
    if name == "vector_sum":  # Eq. 1 as the paper has it: these robots move at their command at once
        return speed | {"lead_s": 0.0, "turn_speed_frac": 1.0, "scale_time_s": 0.0}
    if name == "source_estimator":  # the default Eq. 2 fit: a steady field, which this is not
        return speed
    # MOX readings deconvolved on board: a hit is ten times the estimate's noise, put where the
    # robot was the estimate's lag before. Raw MOX readings: the trackers are told the sensor's
    # time constants: a decaying reading is no hit (HitDetector), and a reading is put where the
    # robot was half a rise time before
    inverse = TurbulentWorld.setting_deconvolver(setting)
    if inverse is not None:
        threshold = max(HIT_THRESHOLD, HIT_NOISE_MULTIPLE * setting.noise_sigma * inverse.noise_gain)
        hit, lag = speed | {"threshold": threshold, "mox_decay_s": None}, inverse.lag_s
    else:
        hit = speed | {"threshold": HIT_THRESHOLD, "mox_decay_s": setting.mox_decay_s if setting.mox else None}
        lag = setting.mox_rise_s / 2 if setting.mox else 0.0
    if name == "surge_cast":
        return hit
    n0, n1, e0, e1 = setting.bounds_m
    belief = hit | {"search_area": {"north_m": (n0, n1), "east_m": (e0, e1)}, "reading_lag_s": lag}
    if name == "swarm_belief":  # its waiting robots beyond the separation kept, as a scenario must have them
        keep = None if setting.min_separation_m is None else setting.min_separation_m + setting.separation_buffer_m
        belief["standoff_m"] = least_standoff_m(keep)
    return belief


def build_controller(name: str, setting: TurbulentSetting):
    """`name` as this experiment flies it: ours with controller_params(); another registered kind
    (a plugin's) with those of the trackers' parameters it takes, one robot at a time if it has
    no decide_batch."""
    geometry = SensorGeometry.ring(setting.n_sensors, setting.frame_radius_m)
    if name in CONTROLLERS:
        return controller_registry.build_controller(name, geometry, **controller_params(name, setting))
    if name not in controller_registry.names():
        raise ValueError(f"controller must be a registered kind ({', '.join(controller_registry.names())}), "
                         f"got {name!r}")
    ours = controller_params("swarm_belief", setting)
    ours.pop("standoff_m")  # swarm_belief's own; a plugin's parameter of that name may mean something else
    given = controller_registry.accepted_params(name, ours)
    return controller_registry.build_batch_controller(name, geometry, **given)


@dataclass
class Result:
    setting: str
    controller: str
    runs: int
    success_rate: float
    path_efficiency: float  # mean over the successful runs
    time_to_source_s: float  # mean over the successful runs
    blocked_moves_per_run: float  # moves cancelled by a wall, the room's edge or another robot
    seconds: float
    per_run: dict = field(default_factory=dict, repr=False)


def fly(setting: TurbulentSetting, controller: str, runs: int, seed: int) -> tuple[Result, TurbulentWorld]:
    t0 = time.perf_counter()
    world = TurbulentWorld(setting, runs, np.random.default_rng(seed))
    ctl = build_controller(controller, setting)
    while not world.over:
        world.step(ctl.decide_batch(world.observe()).vel_ne_mps)
    m = world.metrics()
    ok = m["success"]
    return Result(setting.name, controller, runs, float(ok.mean()), mean_where(m["path_efficiency"], ok),
                  mean_where(m["time_s"], ok),
                  float(m["collisions"].mean()), time.perf_counter() - t0, m), world


@dataclass
class Declaration:
    """A controller that declares the source itself, flown as the bridge flies it: each run ends
    when a robot declares the source (or at the time limit), the robots flying on past it until
    then. Right: the declaring robot within DECLARED_NEAR_M of the true source (where it is, as
    a live summary's final distance; the place it takes for the source is within declare_m of
    it); the time and the path efficiency are the declaring robot's, mean over the right
    declarations."""

    setting: str
    controller: str
    runs: int
    declared_rate: float
    right_rate: float
    time_s: float
    path_efficiency: float  # (its shortest way - ARRIVAL_RADIUS_M) / the path it flew until it declared
    farthest_m: float  # the worst declaration's distance from the true source
    seconds: float


def fly_to_declaration(setting: TurbulentSetting, controller: str, runs: int, seed: int) -> Declaration:
    """The runs of fly() (the same maps for the same seed), each until a robot declares the
    source; `controller` must say who would (a `declaring` (E, R) after each decide_batch)."""
    t0 = time.perf_counter()
    world = TurbulentWorld(setting, runs, np.random.default_rng(seed), end_on_arrival=False)
    ctl = build_controller(controller, setting)
    when, far, eff = (np.full(runs, np.nan) for _ in range(3))
    while not world.over:
        cmd = ctl.decide_batch(world.observe())
        declaring = getattr(ctl, "declaring", None)
        if declaring is None:
            raise ValueError(f"controller {controller} does not declare the source (no `declaring`)")
        new = declaring & ~world.ended[:, None]
        for e in np.flatnonzero(new.any(axis=1)):
            r = int(np.flatnonzero(new[e])[0])
            when[e] = world.t
            far[e] = float(np.linalg.norm(world.pos[e, r] - world.sources[e]))
            eff[e] = float(arrival_efficiency(world.start_distance[e, r], world.path[e, r], setting.success_radius_m))
        world.ended |= new.any(axis=1)
        world.step(cmd.vel_ne_mps)
    right = world.ended & (far <= DECLARED_NEAR_M)
    return Declaration(setting.name, controller, runs, float(world.ended.mean()), float(right.mean()),
                       mean_where(when, right), mean_where(eff, right),
                       float(np.nanmax(far)) if world.ended.any() else float("nan"),
                       time.perf_counter() - t0)


def run(settings=SETTINGS, controllers=CONTROLLERS, runs: int = 50, seed: int = 0, progress=None,
        executor: Executor | None = None, listener=None, until: str = "arrival") -> list:
    """Every (setting, controller) one task of `executor` (default: here, one after the other):
    scored by arrival (Result, SniffySquad's), or `until` "declared" (Declaration: controllers
    that declare the source only, else ValueError)."""
    check_until(until, controllers)
    fn = fly_to_declaration if until == "declared" else result
    tasks = []
    for k, setting in enumerate(settings):
        # one seed a setting, the same maps for every controller; a shipped setting keeps its
        # own (its place in SETTINGS), so a run of some settings repeats the full run's figures
        offset = map_index(setting) if setting in SETTINGS else k
        tasks += [Task(f"{setting.name} / {name}", fn, (setting, name, runs, seed + offset)) for name in controllers]
    results = (executor or InProcessExecutor()).map(tasks, listener)
    for r in results if progress else ():
        progress(r)
    return results


def map_index(setting: TurbulentSetting) -> int:
    """A shipped setting's maps: its place in SETTINGS, or that of the setting whose maps it flies."""
    name = SAME_MAPS_AS.get(setting.name, setting.name)
    return next(i for i, s in enumerate(SETTINGS) if s.name == name)


def result(setting: TurbulentSetting, controller: str, runs: int, seed: int) -> Result:
    """fly()'s Result alone (the world, with every puff, stays where it was flown)."""
    return fly(setting, controller, runs, seed)[0]


def declares(controller: str) -> bool:
    """Whether `controller` declares the source itself (says who would, `declaring`)."""
    return hasattr(build_controller(controller, BASE), "declaring")


def check_until(until: str, controllers) -> None:
    """ValueError, naming what is wrong, unless every controller can be flown `until`."""
    if until not in ("arrival", "declared"):
        raise ValueError(f"until must be 'arrival' or 'declared', got {until!r}")
    silent = [n for n in controllers if until == "declared" and not declares(n)]
    if silent:
        able = [n for n in CONTROLLERS if declares(n)]
        raise ValueError(f"--until declared needs controllers that declare the source themselves ({', '.join(able)} "
                         f"of ours); these do not: {', '.join(silent)} (fly them --until arrival)")


def mean_where(a: np.ndarray, mask: np.ndarray) -> float:
    """The mean of `a` over the runs `mask` picks (NaN-skipping); NaN if it picks none."""
    return float(np.nanmean(a[mask])) if mask.any() else float("nan")


def cell(x: float, fmt: str) -> str:
    """A table's figure, or "-" where there is none (no run succeeded or declared)."""
    return "-" if np.isnan(x) else format(x, fmt)


def table_declared(results: list[Declaration]) -> str:
    lines = [f"| setting | controller | declared | right (within {DECLARED_NEAR_M:g} m) | time to declare (s) | "
             "path efficiency to the declaration | farthest declaration (m) |", "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.setting} | {r.controller} | {100 * r.declared_rate:.0f} % | {100 * r.right_rate:.0f} % | "
                     f"{cell(r.time_s, '.1f')} | {cell(r.path_efficiency, '.2f')} | {cell(r.farthest_m, '.2f')} |")
    return "\n".join(lines)


def table(results: list[Result]) -> str:
    lines = ["| setting | controller | success | path efficiency | time to source (s) | blocked moves/run |",
             "|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.setting} | {r.controller} | {100 * r.success_rate:.0f} % | {cell(r.path_efficiency, '.2f')} | "
                     f"{cell(r.time_to_source_s, '.1f')} | {r.blocked_moves_per_run:.1f} |")
    return "\n".join(lines)


def plot_tracks(setting: TurbulentSetting, controllers, out: Path, seed: int = 0, episode: int = 0) -> Path:
    """One run of each controller over a snapshot of its plume at the end (the same map)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(3, len(controllers))
    rows = -(-len(controllers) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 2.9 * rows), squeeze=False)
    for ax in axes.flat[len(controllers):]:
        ax.set_visible(False)
    n0, n1, e0, e1 = setting.bounds_m
    for ax, name in zip(axes.flat, controllers):
        _, world = fly(setting, name, episode + 1, seed)
        en, nn = np.meshgrid(np.linspace(e0, e1, 160), np.linspace(n0, n1, 80))
        grid = np.broadcast_to(np.stack([nn, en], -1), (world.n_envs, *nn.shape, 2))
        conc = world.plume.concentration(grid, 0.0)[episode]
        ax.imshow(np.log10(conc + 1.0), origin="lower", extent=(e0, e1, n0, n1), cmap="Greys", aspect="equal")
        track = np.array(world.trajectory)[:, episode]  # (T, R, 2)
        for r in range(track.shape[1]):
            ax.plot(track[:, r, 1], track[:, r, 0], lw=1.0)
            ax.plot(track[0, r, 1], track[0, r, 0], "o", ms=3, color="k")
        for w in world.walls[episode]:
            ax.plot([w[1], w[3]], [w[0], w[2]], color="tab:brown", lw=3)
        src = world.sources[episode]
        ax.plot(src[1], src[0], "*", color="red", ms=10)
        found = "found" if world.done_episode()[episode] else "not found"
        ax.set_title(f"{name}: {found} in {world.t:.0f} s", fontsize=9)
        ax.set_xlabel("east (m, downwind)")
        ax.set_ylabel("north (m)")
    fig.suptitle(f"{setting.name}: tracks over the plume at the end (log10 mg/m^3 + 1)", fontsize=10)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"tracks_{re.sub(r'[^A-Za-z0-9.]+', '_', setting.name).strip('_')}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

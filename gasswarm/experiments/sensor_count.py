"""The paper's Sect. 4.1 study: how far from the source a vector-sum robot ends, by sensor count.

Source at (0, 0); the robot starts 50 m away at bearing 30 deg; each of N sensors (N in 3, 10,
30, 100, 300, 500, the paper's standard model: a ring) gets N(0, 2) noise every step; 200
episodes per N; the distance left at the end of each episode is recorded (Fig. 5).

The paper does not give the frame radius, the steps per episode or its Eq. 2 fit. Defaults
here: radius 0.025 m, 100 steps of 1 m (speed 1.0, as in its RL setup, Sect. 4.2.1), and the
Eq. 2 fit spanning 1000 at the source to 100 at 50 m with beta = 55 m; `sweep()` shows how the
result moves with each. The source-estimating controller is flown in the same episodes (same
noise draws) beside vector-sum.

Vector-sum gives two rows: the paper's Eq. 1 on robots that move at their command at once (the
reproduction), and the law the bridge flies (lead, turn and scale speed: controllers/vector_sum.py)
on robots that answer like ArduCopter SITL (core/response.py), deciding at the bridge's 10 Hz for
the same time: the same controller object as a live vehicle's, in the batch.
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from gasswarm.config import controller_registry
from gasswarm.config.controller_registry import build_controller
from gasswarm.config.controllers import CalibrationConfig
from gasswarm.core.calibration import STUDY_BETA_M, Eq2Calibration
from gasswarm.core.response import ARDUCOPTER_SITL
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.batchsim.rollout import rollout
from gasswarm.batchsim.simulator import BatchSimulator
from gasswarm.experiments.executors import Executor, Task
from gasswarm.experiments.executors.local import InProcessExecutor
from gasswarm.fields.plumes import SqrtDistancePlume

# Fig. 5, as printed: five values for six models (the 500-sensor value is not given).
PAPER_REMAINING_M = {3: 41.48, 10: 31.05, 30: 4.03, 100: 1.09, 300: 0.61}
CONTROLLERS = ("vector_sum", "source_estimator")
EQ1 = {"lead_s": 0.0, "turn_speed_frac": 1.0, "scale_time_s": 0.0}  # the paper's law, nothing on top
EQ1_ROW = "vector_sum: Eq. 1, ideal response"
LIVE_ROW = "vector_sum: live law, ArduCopter SITL response"
LIVE_DT_S = 0.1  # the live law decides at the bridge's control rate (flight.control_rate_hz 10)
# the rows each controller gives: (label, its params beyond speed, the simulated response, the
# decision period: the paper's 1 m steps of 1 s, or the bridge's 10 Hz over the same time)
ROWS = {"vector_sum": ((EQ1_ROW, EQ1, None, 1.0), (LIVE_ROW, {}, ARDUCOPTER_SITL, LIVE_DT_S)),
        "source_estimator": (("source_estimator", {}, None, 1.0),)}


def fit_for_beta(beta: float) -> Eq2Calibration:
    """The Eq. 2 fit with this beta reading 1000 at the source and 100 at 50 m (the start)."""
    return Eq2Calibration.spanning(beta)


@dataclass(frozen=True)
class Settings:
    counts: tuple[int, ...] = (3, 10, 30, 100, 300, 500)
    episodes: int = 200
    steps: int = 100
    radius_m: float = 0.025
    noise_sigma: float = 2.0
    speed_mps: float = 1.0
    start_distance_m: float = 50.0
    start_bearing_deg: float = 30.0
    beta: float = STUDY_BETA_M
    seed: int = 0
    controllers: tuple[str, ...] = CONTROLLERS

    def __post_init__(self) -> None:
        bad = [c for c in self.controllers if c not in controller_registry.names()]
        if bad:
            raise ValueError(f"controllers must be registered kinds ({', '.join(controller_registry.names())}), "
                             f"got {bad}")
        if min(self.counts) < 3:
            raise ValueError(f"sensor counts must be >= 3 (vector-sum's minimum), got {list(self.counts)}")
        for name in ("episodes", "steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.radius_m <= 0 or self.speed_mps <= 0 or self.noise_sigma < 0:
            raise ValueError("radius_m and speed_mps must be > 0 and noise_sigma >= 0")
        fit_for_beta(self.beta)


@dataclass
class Row:
    controller: str
    sensors: int
    mean_m: float
    std_m: float
    median_m: float
    p90_m: float
    path_efficiency: float
    paper_m: float | None
    distances_m: list = field(default_factory=list, repr=False)

    def public(self) -> dict:
        d = asdict(self)
        d.pop("distances_m")
        return d


def study_controller(name: str, params: dict, layout: np.ndarray, fit: Eq2Calibration, speed_mps: float):
    """`name` from the registry, as the study flies it: its speed, and for the estimator the
    study's Eq. 2 fit and an arrival in one step (1 m steps of 1 s)."""
    if name == "source_estimator":
        params = {**params, "calibration": CalibrationConfig.of(fit), "approach_gain_per_s": 1.0}
    if name not in ROWS:  # another kind (a plugin's): its speed if it takes one, one robot at a time without decide_batch
        given = controller_registry.accepted_params(name, {"speed_mps": speed_mps, **params})
        return controller_registry.build_batch_controller(name, SensorGeometry(layout), **given)
    return build_controller(name, SensorGeometry(layout), speed_mps=speed_mps, **params)


def rows_of(name: str):
    """The rows `name` gives: ours as ROWS says, any other kind one row of the paper's 1 m steps."""
    return ROWS.get(name, ((name, {}, None, 1.0),))


def run(settings: Settings, progress=None, labels: frozenset[str] | None = None, executor: Executor | None = None,
        listener=None) -> list[Row]:
    """Every row of settings.controllers (ROWS), or only those labelled `labels`; each row one
    task of `executor` (default: here, one after the other)."""
    rows = (executor or InProcessExecutor()).map(row_tasks(settings, labels), listener)
    for r in rows if progress is not None else ():
        progress(r)
    return rows


def row_tasks(settings: Settings, labels: frozenset[str] | None = None) -> list[Task]:
    """One task per row, in the table's order."""
    seeds = np.random.SeedSequence(settings.seed).spawn(len(settings.counts))
    tasks = []
    for n, seed in zip(settings.counts, seeds):
        for name in settings.controllers:
            for label, params, response, dt_s in rows_of(name):
                if labels is None or label in labels:
                    # the same seed for every controller: they meet the same noise draws
                    tasks.append(Task(f"N={n} / {label}", row, (settings, n, seed, name, label, params, response, dt_s)))
    return tasks


def row(settings: Settings, n: int, seed: np.random.SeedSequence, name: str, label: str, params: dict,
        response, dt_s: float) -> Row:
    """One row: `name` with N = n sensors over settings.episodes episodes, its noise from `seed`."""
    fit = fit_for_beta(settings.beta)
    plume = SqrtDistancePlume((0.0, 0.0), fit.alpha, fit.beta, fit.gamma)
    bearing = np.radians(settings.start_bearing_deg)
    start = settings.start_distance_m * np.array([np.cos(bearing), np.sin(bearing)])
    layout = SensorGeometry.ring(n, settings.radius_m).positions_body_m
    sim = BatchSimulator(plume, np.broadcast_to(start, (settings.episodes, 1, 2)).copy(), layout,
                         dt_s=dt_s, noise_sigma=settings.noise_sigma, rng=np.random.default_rng(seed),
                         response=response)
    ctl = study_controller(name, params, layout, fit, settings.speed_mps)
    result = rollout(sim, ctl, int(round(settings.steps / dt_s)))
    d = result.final_distance_m[:, 0]
    return Row(label, n, float(d.mean()), float(d.std()), float(np.median(d)), float(np.percentile(d, 90)),
               float(result.path_efficiency.mean()), PAPER_REMAINING_M.get(n), d.tolist())


SWEEPS = {"radius_m": (0.01, 0.025, 0.05), "steps": (60, 100, 150), "beta": (51.0, 55.0, 100.0, 1000.0)}


def sweep(settings: Settings, progress=None, executor: Executor | None = None) -> list[dict]:
    """Vector-sum's mean remaining distance per N as each undocumented parameter moves alone."""
    out = []
    for param, values in SWEEPS.items():
        for value in values:
            rows = run(replace(settings, controllers=("vector_sum",), **{param: value}), labels=frozenset({EQ1_ROW}),
                       executor=executor)
            out.append({"parameter": param, "value": value, **{str(r.sensors): round(r.mean_m, 2) for r in rows}})
            if progress is not None:
                progress(out[-1])
    return out


def markdown_table(rows: list[Row]) -> str:
    names = list(dict.fromkeys(r.controller for r in rows))
    head = "| sensors | paper (m) | " + " | ".join(f"{n} mean +- std (m) | {n} path eff." for n in names) + " |"
    lines = [head, "|" + "---|" * (2 + 2 * len(names))]
    for n in sorted({r.sensors for r in rows}):
        cells = []
        for name in names:
            r = next(x for x in rows if x.sensors == n and x.controller == name)
            cells += [f"{r.mean_m:.2f} +- {r.std_m:.2f}", f"{r.path_efficiency:.2f}"]
        paper = PAPER_REMAINING_M.get(n)
        lines.append(f"| {n} | {'-' if paper is None else f'{paper:.2f}'} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def sweep_table(sweep_rows: list[dict]) -> str:
    counts = [k for k in sweep_rows[0] if k not in ("parameter", "value")]
    lines = ["| parameter | value | " + " | ".join(f"N={c}" for c in counts) + " |", "|" + "---|" * (2 + len(counts))]
    for r in sweep_rows:
        lines.append(f"| {r['parameter']} | {r['value']:g} | " + " | ".join(f"{r[c]:.2f}" for c in counts) + " |")
    return "\n".join(lines)


def write_outputs(rows: list[Row], settings: Settings, out_dir: Path, sweep_rows: list[dict] | None = None) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, md_path, png_path = out_dir / "sensor_count.csv", out_dir / "sensor_count.md", out_dir / "sensor_count.png"
    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0].public()))
        writer.writeheader()
        for r in rows:
            writer.writerow(r.public())
    md = [f"# Sensor count study (paper Sect. 4.1)\n\nSettings: `{json.dumps(asdict(settings))}`\n",
          markdown_table(rows),
          "\nThe paper prints five values for six models; the 500-sensor value is not given."]
    if sweep_rows:
        md += ["\n## Vector-sum (Eq. 1), mean remaining distance as one setting moves\n", sweep_table(sweep_rows)]
    md_path.write_text("\n".join(md) + "\n")
    _plot(rows, png_path)
    return {"csv": str(csv_path), "markdown": str(md_path), "plot": str(png_path)}


def _plot(rows: list[Row], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = sorted({r.sensors for r in rows})
    names = list(dict.fromkeys(r.controller for r in rows))
    fig, ax = plt.subplots(figsize=(8, 5), dpi=110)
    width = 0.8 / len(names)
    for k, name in enumerate(names):
        data = [next(r for r in rows if r.sensors == n and r.controller == name).distances_m for n in counts]
        pos = np.arange(len(counts)) + (k - (len(names) - 1) / 2) * width
        box = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True, showfliers=False)
        for patch in box["boxes"]:
            patch.set_facecolor(f"C{k}")
            patch.set_alpha(0.6)
        ax.plot([], [], "s", color=f"C{k}", label=name)
    paper = [(i, PAPER_REMAINING_M[n]) for i, n in enumerate(counts) if n in PAPER_REMAINING_M]
    if paper:
        ax.plot(*zip(*paper), "r*", ms=12, label="paper (Fig. 5, mean)")
    ax.set_xticks(range(len(counts)), [str(n) for n in counts])
    ax.set_yscale("log")
    ax.set_xlabel("number of sensors")
    ax.set_ylabel("distance remaining from the source (m)")
    ax.set_title("Remaining distance after one episode, noise N(0, 2) per sensor")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)

"""`gasswarm report RUN_DIR`: the plots of one flown run, from what the run wrote (config.json,
summary.json, the flight log, the vehicles' .tlog files), as PNGs and one self-contained HTML
page (the images inline, nothing fetched).

- tracks.png: each vehicle's track over the plume it searched;
- readings.png: each vehicle's sensor readings over time (faulty readings left out);
- velocity.png: commanded against achieved velocity, north and east, per vehicle;
- setpoint_gaps.png: the time between consecutive velocity setpoints sent, per vehicle (from
  the .tlog: what went out on the wire; its wall times scaled by the autopilot's speed-up);
- separation.png: the horizontal distance of each pair over time, with min_separation_m.
"""

from __future__ import annotations

import base64
import html
import itertools
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display on the machines this runs on
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gasswarm.bridge.link.settings import LinkSettings  # noqa: E402
from gasswarm.bridge.link.telemetry import has_fix  # noqa: E402
from gasswarm.bridge.outputs.flight_log import read_log  # noqa: E402
from gasswarm.bridge.outputs.trajectory_plot import plot_trajectories  # noqa: E402
from gasswarm.config import ConfigError, ScenarioConfig  # noqa: E402
from gasswarm.mavlink.tlog import read_tlog  # noqa: E402

SETPOINT = "SET_POSITION_TARGET_LOCAL_NED"


def load_run(run_dir: Path) -> tuple[ScenarioConfig, dict, dict[str, list[dict]]]:
    """The run's config, summary and flight-log rows by vehicle; a clear error for a directory
    that is not a run."""
    run_dir = Path(run_dir)
    missing = [n for n in ("config.json", "summary.json") if not (run_dir / n).is_file()]
    if missing:
        raise ConfigError(f"run directory {str(run_dir)!r}: no {', '.join(missing)} in it "
                          f"(a run directory is what `gasswarm fly` writes under output.dir)")
    cfg = ScenarioConfig.model_validate_json((run_dir / "config.json").read_text())
    summary = json.loads((run_dir / "summary.json").read_text())
    log_path = run_dir / Path(summary["flight_log"]).name
    rows: dict[str, list[dict]] = {v.name: [] for v in cfg.vehicles}
    for r in read_log(log_path) if log_path.is_file() else []:
        rows.setdefault(r["vehicle"], []).append(r)
    return cfg, summary, rows


def setpoint_times(msgs: list, gcs_sysid: int) -> np.ndarray:
    """Log times (wall s) of the velocity setpoints the bridge sent, from one link's .tlog messages."""
    return np.array([m._timestamp for m in msgs if m.get_type() == SETPOINT and m.get_srcSystem() == gcs_sysid])


def tlog_tracks(msgs: dict[str, list], sysids: dict[str, int], frame, speedup: float = 1.0) -> dict:
    """name -> (times s, (T, 2) positions NE m) from the GLOBAL_POSITION_INT each vehicle sent
    (`msgs`: name -> the .tlog messages that hold them): the whole run, on the ground too (the
    flight log ends with a vehicle's seek). Times are the autopilot's seconds from the first
    logged message (wall x speed-up)."""
    raw = {n: [(m._timestamp, m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0) for m in ms
               if m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == sysids.get(n) and has_fix(m)]
           for n, ms in msgs.items()}
    t0 = min((r[0][0] for r in raw.values() if r), default=0.0)
    out = {}
    for n, r in raw.items():
        if r:
            a = np.array(r)
            out[n] = ((a[:, 0] - t0) * speedup, np.array([frame.to_ned(*x[1:])[:2] for x in a]))
    return out


def log_tracks(rows: dict[str, list[dict]]) -> dict:
    """name -> (flight time s, (T, 2) positions NE m) from the flight log (the seek only)."""
    return {n: (np.array([r["t_s"] for r in rs]), np.array([[r["pos_n_m"], r["pos_e_m"]] for r in rs]))
            for n, rs in rows.items() if rs}


def pair_distances(tracks: dict, step_s: float = 0.1) -> dict[tuple[str, str], tuple]:
    """(a, b) -> (times, horizontal distances) on a common time grid where both are known."""
    tracks = {n: tp for n, tp in tracks.items() if len(tp[0]) >= 2}
    out = {}
    for a, b in itertools.combinations(sorted(tracks), 2):
        (ta, pa), (tb, pb) = tracks[a], tracks[b]
        lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
        if hi <= lo:
            continue
        t = np.arange(lo, hi, step_s)
        da = np.stack([np.interp(t, ta, pa[:, k]) for k in (0, 1)], axis=1)
        db = np.stack([np.interp(t, tb, pb[:, k]) for k in (0, 1)], axis=1)
        out[(a, b)] = (t, np.hypot(*(da - db).T))
    return out


def _grid(n: int):
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n + 0.6), dpi=100, squeeze=False, sharex=True)
    return fig, axes[:, 0]


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_readings(path: Path, rows: dict[str, list[dict]]) -> Path:
    names = [n for n, rs in rows.items() if rs]
    fig, axes = _grid(max(len(names), 1))
    for ax, name in zip(axes, names):
        t = np.array([r["t_s"] for r in rows[name]])
        values = np.array([r["values"] for r in rows[name]], dtype=float)
        valid = np.array([r["valid"] for r in rows[name]], dtype=bool)
        values[~valid] = np.nan
        for k in range(values.shape[1]):
            ax.plot(t, values[:, k], lw=0.8, label=f"sensor {k}")
        ax.plot(t, np.nanmean(values, axis=1), "k", lw=1.6, label="mean")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_ylabel(f"{name}\nreading")
        ax.legend(loc="upper left", fontsize=7, ncol=min(values.shape[1] + 1, 7))
    axes[-1].set_xlabel("flight time (s)")
    return _save(fig, path)


def plot_velocity(path: Path, rows: dict[str, list[dict]]) -> Path:
    names = [n for n, rs in rows.items() if rs]
    fig, axes = _grid(max(len(names), 1))
    for ax, name in zip(axes, names):
        t = np.array([r["t_s"] for r in rows[name]])
        for comp, colour in (("n", "tab:blue"), ("e", "tab:orange")):
            ax.plot(t, [r[f"cmd_v{comp}_mps"] for r in rows[name]], "--", color=colour, lw=1.0,
                    label=f"commanded {comp.upper()}")
            ax.plot(t, [r[f"vel_{comp}_mps"] for r in rows[name]], color=colour, lw=1.4, label=f"achieved {comp.upper()}")
        ax.set_ylabel(f"{name}\nm/s")
        ax.legend(loc="upper left", fontsize=7, ncol=4)
    axes[-1].set_xlabel("flight time (s)")
    return _save(fig, path)


def plot_setpoint_gaps(path: Path, times: dict[str, np.ndarray], speedup: float = 1.0) -> tuple[Path, dict[str, float]]:
    """times: wall seconds; the gaps are drawn in the autopilot's seconds (wall x speed-up)."""
    fig, axes = _grid(1)
    worst = {}
    t0 = min((t[0] for t in times.values() if len(t)), default=0.0)
    for name, t in times.items():
        if len(t) < 2:
            continue
        gaps = np.diff(t) * speedup
        worst[name] = round(float(gaps.max()), 3)
        axes[0].plot((t[1:] - t0) * speedup, gaps * 1000.0, lw=0.8, label=f"{name} (worst {gaps.max() * 1000:.0f} ms)")
    axes[0].set_yscale("log")
    axes[0].set_ylabel("gap to the previous setpoint (ms)")
    axes[0].set_xlabel(f"time (s{f', wall x speed-up {speedup:g}' if speedup != 1 else ''})")
    axes[0].legend(loc="upper left", fontsize=8)
    return _save(fig, path), worst


def plot_separation(path: Path, pairs: dict, min_separation_m: float, xlabel: str) -> tuple[Path, dict[str, float]]:
    fig, axes = _grid(1)
    closest = {}
    for (a, b), (t, d) in pairs.items():
        closest[f"{a}-{b}"] = round(float(d.min()), 3)
        axes[0].plot(t, d, lw=1.2, label=f"{a}-{b} (closest {d.min():.2f} m)")
    axes[0].axhline(min_separation_m, color="r", ls="--", lw=1.0, label=f"min_separation_m {min_separation_m:g}")
    axes[0].set_ylabel("horizontal distance (m)")
    axes[0].set_xlabel(xlabel)
    axes[0].set_ylim(bottom=0)
    axes[0].legend(loc="upper right", fontsize=8)
    return _save(fig, path), closest


def write_report(run_dir: Path, out_dir: Path | None = None, gcs_sysid: int = LinkSettings().gcs_sysid) -> dict:
    """Writes the PNGs and report.html into out_dir (default RUN_DIR/report); returns what it
    wrote and the figures it read off the logs."""
    run_dir = Path(run_dir)
    cfg, summary, rows = load_run(run_dir)
    out = Path(out_dir or run_dir / "report")
    out.mkdir(parents=True, exist_ok=True)
    plume = cfg.build_plume()
    tracks = {n: np.array([[r["pos_n_m"], r["pos_e_m"]] for r in rs]).reshape(-1, 2) for n, rs in rows.items()}
    site = cfg.site.build()
    pngs = {"tracks": plot_trajectories(out / "tracks.png", plume, tracks, cfg.flight.altitude_m,
                                        f"{cfg.name}: {cfg.controller.kind}", None if site is None else site.as_array()),
            "readings": plot_readings(out / "readings.png", rows),
            "velocity": plot_velocity(out / "velocity.png", rows)}
    speedup = getattr(cfg.autopilot, "speedup", 1.0)
    tlogs = {n: list(read_tlog(run_dir / f"{n}.tlog")) for n in rows if (run_dir / f"{n}.tlog").is_file()}
    times = {n: setpoint_times(ms, gcs_sysid) for n, ms in tlogs.items()}
    pngs["setpoint_gaps"], worst_gap = plot_setpoint_gaps(out / "setpoint_gaps.png", times, speedup)
    if tlogs:  # the whole run from the telemetry, landed vehicles included
        sysids = {v.name: v.sysid for v in cfg.vehicles}
        pairs = pair_distances(tlog_tracks(tlogs, sysids, cfg.origin.build(), speedup))
        xlabel = "time from the first message (s, the autopilot's)"
    else:
        pairs, xlabel = pair_distances(log_tracks(rows)), "flight time (s, the seek only: no .tlog)"
    pngs["separation"], closest = plot_separation(out / "separation.png", pairs, cfg.safety.min_separation_m,
                                                  xlabel)
    figures = {"worst_setpoint_gap_s": worst_gap, "closest_approach_m": closest}
    page = out / "report.html"
    page.write_text(_html(cfg, summary, pngs, figures))
    return {"html": str(page), "pngs": {k: str(v) for k, v in pngs.items()}, **figures}


CAPTIONS = {"tracks": "Tracks over the plume (start: circle, end: square)",
            "readings": "Sensor readings (faulty readings left out)",
            "velocity": "Commanded (dashed) and achieved velocity",
            "setpoint_gaps": "Time between velocity setpoints on the wire (from the .tlog)",
            "separation": "Horizontal distance of each pair"}


def _html(cfg: ScenarioConfig, summary: dict, pngs: dict[str, Path], figures: dict) -> str:
    cols = ("vehicle", "outcome", "final_distance_m", "path_length_m", "time_s", "landed")
    head = "".join(f"<th>{c}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(v.get(c)))}</td>" for c in cols) + "</tr>"
                   for v in summary.get("vehicles", []))
    imgs = "".join(f"<figure><img alt='{k}' src='data:image/png;base64,"
                   f"{base64.b64encode(Path(p).read_bytes()).decode()}'><figcaption>{CAPTIONS[k]}</figcaption></figure>"
                   for k, p in pngs.items())
    facts = _figures_table(figures, cfg.safety.min_separation_m)
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(cfg.name)} report</title>"
            "<style>body{font-family:sans-serif;max-width:960px;margin:auto}table{border-collapse:collapse}"
            "td,th{border:1px solid #999;padding:2px 8px}img{max-width:100%}</style></head><body>"
            f"<h1>{html.escape(cfg.name)}</h1><p>{html.escape(summary.get('run_dir', ''))}</p>"
            f"<table><tr>{head}</tr>{body}</table>{facts}{imgs}</body></html>")


def _figures_table(figures: dict, min_separation_m: float) -> str:
    """What the report read off the logs, as a table: the worst setpoint gap per vehicle and the
    closest approach per pair, against min_separation_m."""
    rows = [(f"worst setpoint gap, {name}", f"{gap * 1000:.0f} ms", "")
            for name, gap in figures["worst_setpoint_gap_s"].items()]
    rows += [(f"closest approach, {pair}", f"{d:.2f} m",
              "ok" if d >= min_separation_m else f"below min_separation_m {min_separation_m:g}")
             for pair, d in figures["closest_approach_m"].items()]
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows)
    return f"<h2>Read off the logs</h2><table><tr><th>figure</th><th>value</th><th>check</th></tr>{body}</table>"

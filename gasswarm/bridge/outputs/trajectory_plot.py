"""The run's plot: every vehicle's track over the plume field it searched."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display on the machines this runs on
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gasswarm.fields.plumes import PlumeModel  # noqa: E402


def plot_trajectories(path: Path, plume: PlumeModel, tracks: dict[str, np.ndarray], height_m: float,
                      title: str = "", walls_ne_m: np.ndarray | None = None) -> Path:
    """tracks: vehicle name -> (T, 2) positions [north, east] in metres; walls_ne_m: the site
    map's (K, 4) [n0, e0, n1, e1] segments, drawn black. East is drawn along x."""
    pts = np.concatenate([t for t in tracks.values() if len(t)] + [plume.source_ne_m[None, :]])
    lo, hi = pts.min(axis=0) - 8.0, pts.max(axis=0) + 8.0
    n_grid, e_grid = np.meshgrid(np.linspace(lo[0], hi[0], 200), np.linspace(lo[1], hi[1], 200), indexing="ij")
    field = plume.concentration(np.stack([n_grid, e_grid], axis=-1), height_m)
    fig, ax = plt.subplots(figsize=(8, 6.5), dpi=110)
    positive = field[field > 0]
    floor = positive.max() * 1e-4 if positive.size else 1.0
    mesh = ax.pcolormesh(e_grid, n_grid, np.log10(np.maximum(field, floor)), shading="auto", cmap="YlOrRd")
    fig.colorbar(mesh, ax=ax, label="log10 concentration")
    for name, track in tracks.items():
        if not len(track):
            continue
        line, = ax.plot(track[:, 1], track[:, 0], lw=1.8, label=name)
        ax.plot(track[0, 1], track[0, 0], "o", color=line.get_color())
        ax.plot(track[-1, 1], track[-1, 0], "s", color=line.get_color(), mec="k")
    for k, (n0, e0, n1, e1) in enumerate(np.zeros((0, 4)) if walls_ne_m is None else np.asarray(walls_ne_m)):
        ax.plot([e0, e1], [n0, n1], "-", color="k", lw=3, label="walls" if k == 0 else None)
    ax.plot(plume.source_ne_m[1], plume.source_ne_m[0], "*", ms=18, color="k", label="true source")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal")
    ax.set_title(title or "gasswarm flight")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)

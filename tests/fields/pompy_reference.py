"""Runs pompy (Farrell et al.'s puff model, PyPI `pompy`) and prints plume statistics as JSON.

Run by the test environment's own interpreter (.venv-pompy: pompy 0.1.1 with numpy < 1.25,
on which its wind model works), never by the project's: it imports nothing of gasswarm.

    python pompy_reference.py '{"meander": false, "duration_s": 300, "seeds": [1], ...}'

The scenario: wind along +x at u_av, source at (2, 0), probes downwind on the axis and across
it at z = 0 (no vertical dispersion: model_z_disp=False). Prints the per-probe statistics
(plume_stats below, which the test applies to gasswarm's plume too) and the wind's standard
deviation and integral time scale at the source. The wind is pompy's own grid model, or with
"wind": "uniform_ou" one Ornstein-Uhlenbeck meander for the whole field (gasswarm's law).
"""

from __future__ import annotations

import json
import sys

import numpy as np

PROBES_XY_M = [(7.0, 0.0), (12.0, 0.0), (22.0, 0.0), (12.0, 1.0), (12.0, 2.0), (12.0, -1.0)]
SOURCE_XY_M = (2.0, 0.0)


def plume_stats(series: np.ndarray, dt_s: float, threshold: float) -> list[dict]:
    """series (T, P) concentrations: per probe the mean, the intermittency (fraction of time
    above threshold), the number of bursts per second and their mean duration (s)."""
    out = []
    for c in series.T:
        above = c > threshold
        starts = np.flatnonzero(above[1:] & ~above[:-1])
        n_bursts = len(starts) + int(above[0])
        duration = len(c) * dt_s
        out.append({"mean": float(c.mean()), "intermittency": float(above.mean()),
                    "burst_rate_hz": n_bursts / duration,
                    "burst_s": float(above.sum() * dt_s / n_bursts) if n_bursts else 0.0})
    return out


def integral_time_scale(x: np.ndarray, dt_s: float) -> float:
    """Integral of the autocorrelation up to its first zero crossing (s)."""
    x = x - x.mean()
    n = len(x)
    acf = np.correlate(x, x, mode="full")[n - 1:] / (x.var() * np.arange(n, 0, -1))
    first_zero = np.argmax(acf <= 0) if (acf <= 0).any() else n
    return float(acf[:first_zero].sum() * dt_s)


class UniformOUWind:
    """pompy's wind-model interface (update, velocity_at_pos) for a wind that is the same
    everywhere: the mean plus an Ornstein-Uhlenbeck meander per component, as gasswarm's plume
    has with no meander region. Lets the test check pompy's puffs and ours under one wind law."""

    def __init__(self, u_av: float, sigma_mps: float, tau_s: float, rng) -> None:
        self.mean = np.array([u_av, 0.0])
        self.sigma, self.tau, self.rng = sigma_mps, tau_s, rng
        self.state = np.zeros(2)

    def update(self, dt: float) -> None:
        a = np.exp(-dt / self.tau)
        self.state = a * self.state + self.sigma * np.sqrt(1 - a * a) * self.rng.normal(size=2)

    def velocity_at_pos(self, x, y) -> np.ndarray:
        return self.mean + self.state


def run(params: dict, seed: int) -> dict:
    from pompy import models, processors

    rng = np.random.RandomState(seed)
    dt = params.get("dt_s", 0.1)
    region = models.Rectangle(0.0, 40.0, -10.0, 10.0)
    if params.get("wind") == "uniform_ou":
        wind = UniformOUWind(params.get("u_av", 1.0), params["sigma_mps"], params["tau_s"], rng)
    else:  # pompy's own: a grid driven by coloured noise at its corners
        wind = models.WindModel(region, 21, 11, u_av=params.get("u_av", 1.0), v_av=0.0,
                                noise_gain=params.get("noise_gain", 2.0) if params["meander"] else 0.0,
                                noise_damp=0.1, noise_bandwidth=0.2, rng=rng)
    plume = models.PlumeModel(region, SOURCE_XY_M, wind, model_z_disp=False,
                              centre_rel_diff_scale=params["walk_mps"] / np.sqrt(dt),
                              puff_init_rad=params["sigma0_m"], puff_spread_rate=2.0 * params["diffusivity_m2ps"],
                              puff_release_rate=params["release_rate_hz"], init_num_puffs=1,
                              max_num_puffs=100_000, rng=rng)
    conc = processors.ConcentrationValueCalculator(params["puff_mass_mg"])
    px = np.array([p[0] for p in PROBES_XY_M])
    py = np.array([p[1] for p in PROBES_XY_M])
    for _ in range(int(params.get("warm_up_s", 60.0) / dt)):
        wind.update(dt)
        plume.update(dt)
    series, wind_at_source = [], []
    for _ in range(int(params["duration_s"] / dt)):
        wind.update(dt)
        plume.update(dt)
        series.append(conc.calc_conc_list(plume.puff_array, px, py, 0.0))
        wind_at_source.append(wind.velocity_at_pos(*SOURCE_XY_M))
    series, w = np.array(series), np.array(wind_at_source)
    return {"stats": plume_stats(series, dt, params["threshold"]),
            "wind_mean_mps": w.mean(axis=0).tolist(), "wind_std_mps": w.std(axis=0).tolist(),
            "wind_time_scale_s": [integral_time_scale(w[:, k], dt) if w[:, k].std() > 0 else 0.0 for k in range(2)],
            "puffs": len(plume.puffs)}


def main(params: dict) -> dict:
    """One run per seed in params["seeds"]; every figure is the mean over the runs."""
    runs = [run(params, seed) for seed in params["seeds"]]
    mean = lambda key: np.mean([r[key] for r in runs], axis=0).tolist()  # noqa: E731
    stats = [{k: float(np.mean([r["stats"][i][k] for r in runs])) for k in runs[0]["stats"][i]}
             for i in range(len(PROBES_XY_M))]
    return {"stats": stats, "wind_mean_mps": mean("wind_mean_mps"), "wind_std_mps": mean("wind_std_mps"),
            "wind_time_scale_s": mean("wind_time_scale_s") if params["meander"] else [0.0, 0.0]}


if __name__ == "__main__":
    print(json.dumps(main(json.loads(sys.argv[1]))))

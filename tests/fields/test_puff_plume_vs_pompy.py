"""gasswarm's PuffPlume against pompy, an independent implementation of Farrell et al.'s puff
model (PyPI `pompy` 0.1.1), run in its own environment (.venv-pompy, made by `make test`: its
wind model needs numpy < 1.25). Both are given the same physics; the per-probe statistics of
pompy_reference.plume_stats (time-averaged concentration, intermittency, bursts) must agree.

- Steady wind: the two models differ only in release (pompy Poisson, ours periodic) and
  integrator, so the time-averaged field agrees closely.
- Meandering wind, one law for both: pompy's puffs are driven through its wind interface by
  the wind law of ours (one Ornstein-Uhlenbeck meander for the whole field,
  pompy_reference.UniformOUWind), each model with its own random numbers. The intermittency,
  the bursts and the mean field then agree within the tolerances below (a few tens of bursts
  per run: statistical noise is large).
- Pompy's own wind (a grid driven by an underdamped oscillator at its corners, period about
  30 s) is not our meander: `test_pompys_own_wind_is_measured_not_matched` prints how far apart
  they are (docs/measured.md) and only asserts that both make the plume intermittent.

Pompy's figures for the two meandering cases come from pompy_cache.json, written by pompy
itself (GASSWARM_POMPY_REFRESH=1); the steady case runs pompy live each time and must equal its
cached entry, so the cache is pompy's on this machine, not a copy that drifted.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gasswarm.fields.puff_plume import PuffPlume
from tests.fields.pompy_reference import PROBES_XY_M, SOURCE_XY_M, plume_stats

HERE = Path(__file__).parent
ROOT = HERE.parents[1]
DT_S = 0.1
PHYSICS = {"walk_mps": 0.1, "sigma0_m": 0.1, "diffusivity_m2ps": 0.05, "release_rate_hz": 10.0,
           "puff_mass_mg": 100.0, "threshold": 20.0, "noise_gain": 1.0, "u_av": 1.0, "dt_s": DT_S,
           "warm_up_s": 60.0}


def pompy_python() -> Path:
    path = Path(os.environ.get("GASSWARM_POMPY_PYTHON", ROOT / ".venv-pompy" / "bin" / "python"))
    if not path.exists():
        pytest.skip(f"pompy's environment is missing ({path}): `make pompy-env` makes it (`make test` does)")
    return path


# pompy's figures for each case, as pompy computed them (seeded: the same every run; 13 s a
# seed of 300 s, most of these tests' time). GASSWARM_POMPY_REFRESH=1 runs pompy for every case
# and writes them again; the steady case runs pompy live every time and must match its entry.
CACHE = HERE / "pompy_cache.json"


def run_pompy(params: dict, live: bool = False) -> dict:
    key = json.dumps(params, sort_keys=True)
    cache = json.loads(CACHE.read_text()) if CACHE.exists() else {}
    refresh = os.environ.get("GASSWARM_POMPY_REFRESH") == "1"
    if not (live or refresh) and key in cache:
        return cache[key]
    done = subprocess.run([str(pompy_python()), str(HERE / "pompy_reference.py"), json.dumps(params)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    if refresh:
        CACHE.write_text(json.dumps(cache | {key: result}, indent=1, sort_keys=True) + "\n")
    elif key not in cache:
        pytest.fail(f"pompy's figures for {key} are not in {CACHE.name}: GASSWARM_POMPY_REFRESH=1 writes them")
    return result


REGION_M = (0.0, 40.0, -10.0, 10.0)  # pompy's simulation and wind region, x -> north, y -> east


def run_ours(params: dict, sigma_mps: float, tau_s: float, region=REGION_M) -> list[dict]:
    """sigma_mps: the meander's standard deviation at the source."""
    runs = []
    for seed in params["seeds"]:
        # pompy's x axis is our north: a wind from the south (180 deg) blows along +x
        plume = PuffPlume(SOURCE_XY_M, 0.0, params["puff_mass_mg"] / 1e3 * params["release_rate_hz"],
                          params["release_rate_hz"], params["u_av"], 180.0, 1.0, max(tau_s, 1e-3),
                          params["walk_mps"], params["sigma0_m"], params["diffusivity_m2ps"], 120.0, DT_S,
                          np.random.default_rng(seed), meander_region_m=region)
        plume.meander_sigma_mps = sigma_mps / plume.meander_sigma_at(SOURCE_XY_M)
        plume.warm_up(params["warm_up_s"])
        probes = np.array(PROBES_XY_M)
        series = []
        for _ in range(int(params["duration_s"] / DT_S)):
            plume.advance(DT_S)
            series.append(plume.concentration(probes, 0.0))
        runs.append(plume_stats(np.array(series), DT_S, params["threshold"]))
    return [{k: float(np.mean([r[i][k] for r in runs])) for k in runs[0][i]} for i in range(len(PROBES_XY_M))]


def compare(ref: list[dict], ours: list[dict], mean_rel: float, intermittency_abs: float,
            burst_rel: float | None) -> list[str]:
    bad = []
    for probe, r, o in zip(PROBES_XY_M, ref, ours):
        if abs(o["mean"] - r["mean"]) > mean_rel * r["mean"]:
            bad.append(f"{probe}: mean {o['mean']:.1f} vs pompy {r['mean']:.1f}")
        if abs(o["intermittency"] - r["intermittency"]) > intermittency_abs:
            bad.append(f"{probe}: intermittency {o['intermittency']:.2f} vs pompy {r['intermittency']:.2f}")
        if burst_rel is not None and r["burst_s"] > 0 and abs(o["burst_s"] - r["burst_s"]) > burst_rel * r["burst_s"]:
            bad.append(f"{probe}: bursts {o['burst_s']:.1f} s vs pompy {r['burst_s']:.1f} s")
    return bad


@pytest.mark.xdist_group("pompy")
def test_steady_wind_time_averaged_field_agrees_with_pompy():
    params = {**PHYSICS, "meander": False, "duration_s": 120.0, "seeds": [1]}
    ref = run_pompy(params, live=True)
    # pompy itself, now: the cached figures the other cases read are pompy's, to 1e-12 (not to
    # the last digit: in one CI run a probe's mean came out 93.55445216613056 against the
    # cache's ...055, the cause not looked into)
    cached = json.loads(CACHE.read_text())[json.dumps(params, sort_keys=True)]
    assert cached.keys() == ref.keys() and len(cached["stats"]) == len(ref["stats"])
    for c, r in zip(cached["stats"], ref["stats"]):
        assert c.keys() == r.keys() and all(c[k] == pytest.approx(r[k], rel=1e-12, abs=0.0) for k in c), (c, r)
    for key in set(ref) - {"stats"}:
        assert cached[key] == pytest.approx(ref[key], rel=1e-12, abs=1e-15), key
    ours = run_ours(params, 0.0, 1.0)
    # on the axis and 1 m off it the field is continuous (intermittency 1 in both)
    assert not compare(ref["stats"], ours, mean_rel=0.05, intermittency_abs=0.15, burst_rel=None), \
        compare(ref["stats"], ours, 0.05, 0.15, None)


SIGMA_MPS, TAU_S = 0.4, 2.0  # a 2 s meander: enough bursts in 4 x 300 s for stable statistics


@pytest.mark.xdist_group("pompy")
def test_meandering_wind_intermittency_and_bursts_agree_with_pompy():
    params = {**PHYSICS, "meander": True, "wind": "uniform_ou", "sigma_mps": SIGMA_MPS, "tau_s": TAU_S,
              "duration_s": 300.0, "seeds": [1, 2, 3, 4]}
    ref = run_pompy(params)
    assert np.mean(ref["wind_std_mps"]) == pytest.approx(SIGMA_MPS, rel=0.3)
    ours = run_ours(params, SIGMA_MPS, TAU_S, region=None)
    print(json.dumps({"pompy": ref["stats"], "ours": ours}))
    bad = compare(ref["stats"], ours, mean_rel=0.25, intermittency_abs=0.12, burst_rel=0.4)
    assert not bad, bad
    # and the meander matters: without it the probes see a continuous plume, not bursts
    steady = run_ours({**params, "seeds": [1]}, 0.0, 1.0, region=None)
    assert steady[1]["intermittency"] > 0.99 and ref["stats"][1]["intermittency"] < 0.9


@pytest.mark.xdist_group("pompy")
def test_pompys_own_wind_is_measured_not_matched():
    params = {**PHYSICS, "meander": True, "duration_s": 200.0, "seeds": [1, 2]}
    ref = run_pompy(params)
    sigma, tau = float(np.mean(ref["wind_std_mps"])), float(np.mean(ref["wind_time_scale_s"]))
    assert 0.1 < sigma < 1.0 and 1.0 < tau < 20.0, ref
    corners = run_ours(params, sigma, tau)
    uniform = run_ours(params, sigma, tau, region=None)
    print(json.dumps({"pompy": ref["stats"], "corners": corners, "uniform": uniform, "sigma": sigma, "tau": tau}))
    for stats in (ref["stats"], corners, uniform):
        assert all(0.2 < s["intermittency"] < 0.95 for s in stats), stats

import numpy as np
import pytest

from gasswarm.sim.plumes import GaussianPlume
from gasswarm.sim.puff_plume import PuffPlume


def plume(seed=0, **kw):
    kw.setdefault("max_age_s", 1000.0)
    return PuffPlume(rng=np.random.default_rng(seed), **kw)


def test_reproducible_under_a_seed_and_different_across_seeds():
    a, b, c = plume(1), plume(1), plume(2)
    for p in (a, b, c):
        p.advance(20.0)
    np.testing.assert_array_equal(a.puffs, b.puffs)
    pts = np.array([[0.0, 5.0], [1.0, 10.0], [-1.0, 15.0]])
    np.testing.assert_array_equal(a.concentration(pts, 5.0), b.concentration(pts, 5.0))
    assert not np.allclose(a.puffs, c.puffs)


def test_released_mass_is_conserved_in_the_air():
    p = plume(3, emission_rate_gps=2.0, release_rate_hz=5.0, wind_speed_mps=1.0, diffusivity_m2ps=0.05)
    p.advance(12.0)
    # one puff at t = 0, then one every 0.2 s: 61 puffs of 0.4 g
    assert p.released_g == pytest.approx(24.4) and p.airborne_g == pytest.approx(24.4)
    lo = p.puffs.min(axis=0) - 4.0
    hi = p.puffs.max(axis=0) + 4.0
    axes = [np.linspace(lo[k], hi[k], n) for k, n in zip(range(3), (120, 120, 60))]
    n, e, z = np.meshgrid(*axes, indexing="ij")
    c_mg = p.concentration(np.stack([n, e], axis=-1), z)
    mass_g = np.trapezoid(np.trapezoid(np.trapezoid(c_mg, axes[2], axis=2), axes[1], axis=1), axes[0]) / 1e3
    assert mass_g == pytest.approx(p.airborne_g, rel=0.01)


def test_old_puffs_are_removed_and_counted():
    p = plume(4, release_rate_hz=10.0, max_age_s=5.0)
    p.advance(20.0)
    assert p.released_g == pytest.approx(p.airborne_g + p.removed_g)
    assert p.ages_s.max() <= 5.0 and len(p.ages_s) == pytest.approx(50, abs=1)


def test_it_is_intermittent_where_the_gaussian_plume_is_steady():
    p = plume(5, wind_speed_mps=1.0, meander_sigma_mps=0.5, diffusivity_m2ps=0.02, max_age_s=120.0)
    p.advance(60.0)
    probe = np.array([0.0, 15.0])
    series = []
    for _ in range(300):
        p.advance(0.2)
        series.append(float(p.concentration(probe, 5.0)))
    series = np.array(series)
    peak = series.max()
    assert peak > 0
    assert (series < 0.05 * peak).mean() > 0.2  # long quiet spells between puffs
    g = GaussianPlume(wind_speed_mps=1.0)
    assert g.concentration(probe, 5.0) > 0  # the time-averaged model never goes quiet


def test_meander_has_the_configured_spread():
    p = plume(6, meander_sigma_mps=0.4, meander_tau_s=2.0, release_rate_hz=0.01)
    samples = []
    for _ in range(4000):
        p.advance(0.5)
        samples.append(p.meander_ne.copy())
    assert np.std(np.array(samples), axis=0) == pytest.approx([0.4, 0.4], rel=0.1)

import numpy as np
import pytest

from gasswarm.fields.plumes import GaussianPlume
from gasswarm.fields.puff_plume import PuffPlume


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


def test_the_air_goes_round_a_wall_and_no_puff_goes_through_it():
    # the wind blows east; a wall across the plume at east 10 m, north -3 to 3 m
    wall = [[-3.0, 10.0, 3.0, 10.0]]
    p = plume(7, wind_speed_mps=1.0, meander_sigma_mps=0.1, walls_m=wall, max_age_s=60.0)
    before = p.puffs.copy()
    for _ in range(400):
        start = p.puffs[:, :2].copy()
        p.advance(0.1)
        n = len(start)  # puffs released this step have no move to check
        moved_through = (start[:, 1] < 10.0) & (p.puffs[:n, 1] > 10.0) & (np.abs(p.puffs[:n, 0]) < 3.0) \
            & (np.abs(start[:, 0]) < 3.0)
        assert not moved_through.any()
    behind = (p.puffs[:, 1] > 12.0)
    assert behind.sum() > 50  # round the ends and on downwind
    assert (np.abs(p.puffs[behind, 0]) > 1.0).mean() > 0.8  # in the wall's shadow, little
    assert p.released_g == pytest.approx(p.airborne_g + p.removed_g)  # nothing absorbed
    assert before.shape[0] < p.puffs.shape[0]


def test_a_meander_region_varies_the_wind_across_it_with_the_configured_spread():
    p = plume(8, meander_sigma_mps=0.4, meander_tau_s=2.0, release_rate_hz=0.01,
              meander_region_m=(-10.0, 10.0, 0.0, 40.0))
    a, b, corner = [], [], []
    for _ in range(3000):
        p.advance(0.5)
        w = p.wind_at(np.array([[[0.0, 2.0], [0.0, 38.0], [-10.0, 0.0]]]))[0]
        a.append(w[0]), b.append(w[1]), corner.append(w[2])
    a, b, corner = np.array(a), np.array(b), np.array(corner)
    assert np.std(corner, axis=0) == pytest.approx([0.4, 0.4], rel=0.15)  # a corner is its own process
    assert np.std(a[:, 0]) == pytest.approx(p.meander_sigma_at((0.0, 2.0)), rel=0.15)
    assert abs(np.corrcoef(a[:, 0], b[:, 0])[0, 1]) < 0.5  # the two ends of the region drift apart


def test_a_batch_of_plumes_is_one_plume_per_episode_at_its_own_source():
    offsets = np.array([[0.0, 0.0], [5.0, -3.0]])
    p = PuffPlume(n_plumes=2, source_offsets_ne_m=offsets, meander_sigma_mps=0.0, puff_walk_mps=0.0,
                  wind_speed_mps=1.0, rng=np.random.default_rng(0), source_height_m=0.0)
    p.advance(10.0)
    assert p.puffs.shape[0] == 2
    np.testing.assert_allclose(p.puffs[1, :, :2] - p.puffs[0, :, :2], np.broadcast_to(offsets[1], (p.puffs.shape[1], 2)))
    probe = np.array([[[0.0, 3.0]], [[5.0, 0.0]]])  # 3 m downwind of each one's source
    c = p.concentration(probe, 0.0)
    assert c.shape == (2, 1) and c[0, 0] == pytest.approx(c[1, 0]) and c[0, 0] > 0
    assert p.distance_to_source(probe)[:, 0] == pytest.approx([3.0, 3.0])
    with pytest.raises(ValueError, match="batch of 2"):
        p.concentration(np.zeros((3, 1, 2)))


def test_bad_walls_and_region_are_refused():
    with pytest.raises(ValueError, match="walls_m"):
        PuffPlume(walls_m=[[0.0, 1.0, 2.0]])
    with pytest.raises(ValueError, match="meander_region_m"):
        PuffPlume(meander_region_m=(1.0, 0.0, 0.0, 1.0))


def test_advance_to_steps_the_same_however_often_it_is_called():
    """Two bridges (processes) sampling one seeded plume at different moments see the same puffs."""
    a, b = plume(9, max_age_s=60.0), plume(9, max_age_s=60.0)
    for t in np.arange(0.0, 20.0, 0.37):
        a.advance_to(float(t))
    for t in np.arange(0.0, 20.0, 0.05):
        b.advance_to(float(t))
    a.advance_to(20.0), b.advance_to(20.0)
    np.testing.assert_allclose(a.puffs, b.puffs)
    assert a.time_s == pytest.approx(20.0)

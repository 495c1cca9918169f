import numpy as np
import pytest

from gasswarm.fields.plumes import GaussianPlume, SqrtDistancePlume


def test_sqrt_plume_defaults_span_the_papers_range():
    p = SqrtDistancePlume()
    s = p.concentration(np.array([[0.0, 0.0], [50.0, 0.0]]))
    assert s[0] == pytest.approx(1000.0, abs=0.1)
    assert s[1] == pytest.approx(100.0, abs=0.1)


def test_sqrt_plume_is_eq2_by_hand():
    p = SqrtDistancePlume(source_ne_m=(1.0, 2.0), alpha=10.0, beta=30.0, gamma=5.0)
    # point 5 m away (3-4-5 triangle): s = 10 sqrt(25) + 5 = 55
    assert p.concentration(np.array([4.0, 6.0])) == pytest.approx(55.0)
    # beyond beta the square root is clipped: flat at gamma
    assert p.concentration(np.array([100.0, 2.0])) == pytest.approx(5.0)


def test_sqrt_plume_decreases_with_distance_and_inverts():
    p = SqrtDistancePlume()
    d = np.linspace(0, 54, 100)
    s = p.concentration(np.stack([d, np.zeros_like(d)], axis=1))
    assert np.all(np.diff(s) < 0)
    np.testing.assert_allclose(p.distance_from_value(s), d, atol=1e-9)


def test_gaussian_plume_is_zero_upwind_and_symmetric_crosswind():
    g = GaussianPlume(wind_from_deg=270.0)  # blows towards east
    assert g.concentration(np.array([0.0, -5.0]), 5.0) == 0.0
    left, right = g.concentration(np.array([[3.0, 20.0], [-3.0, 20.0]]), 5.0)
    assert left == pytest.approx(right) and left > 0
    assert g.concentration(np.array([0.0, 20.0]), 5.0) > left


def test_gaussian_plume_follows_the_wind_direction():
    g = GaussianPlume(wind_from_deg=0.0)  # from the north: the plume lies to the south
    assert g.concentration(np.array([-20.0, 0.0]), 5.0) > 0
    assert g.concentration(np.array([20.0, 0.0]), 5.0) == 0.0


def test_gaussian_plume_centreline_decays_downwind():
    g = GaussianPlume()
    x = np.linspace(1, 60, 50)
    c = g.concentration(np.stack([np.zeros_like(x), x], axis=1), 5.0)
    assert np.all(np.diff(c) < 0)


@pytest.mark.parametrize("x_m", [5.0, 20.0, 50.0])
def test_gaussian_plume_carries_the_emitted_mass(x_m):
    """Mass flux through a crosswind plane: u * integral of C dy dz over z >= 0 equals Q."""
    g = GaussianPlume(emission_rate_gps=2.0, wind_speed_mps=3.0, stability="C", source_height_m=4.0)
    y = np.linspace(-60, 60, 1201)
    z = np.linspace(0, 80, 801)
    yy, zz = np.meshgrid(y, z, indexing="ij")
    pts = np.stack([yy, np.full_like(yy, x_m)], axis=-1)  # north = crosswind, east = downwind
    c_gm3 = g.concentration(pts, zz) / 1e3
    flux = g.u_mps * np.trapezoid(np.trapezoid(c_gm3, z, axis=1), y)
    assert flux == pytest.approx(2.0, rel=1e-3)


def test_gaussian_plume_rejects_bad_parameters():
    with pytest.raises(ValueError, match="wind_speed_mps"):
        GaussianPlume(wind_speed_mps=0.0)
    with pytest.raises(ValueError, match="stability"):
        GaussianPlume(stability="G")

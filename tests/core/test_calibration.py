import numpy as np
import pytest

from gasswarm.core.calibration import Eq2Calibration


def test_inversion_round_trip_and_clipping():
    cal = Eq2Calibration(alpha=10.0, beta=30.0, gamma=5.0)
    d = np.linspace(0, 30, 31)
    np.testing.assert_allclose(cal.distance(cal.value(d)), d, atol=1e-9)
    assert cal.distance(1e6) == 0.0  # above the fit's maximum: at the source
    assert cal.distance(-1e6) == 30.0  # below gamma: beyond beta


def test_distance_sigma_is_the_first_order_error():
    cal = Eq2Calibration()
    rng = np.random.default_rng(0)
    for d in (5.0, 30.0, 50.0):
        readings = cal.value(d) + rng.normal(0, 2.0, 20000)
        assert np.std(cal.distance(readings)) == pytest.approx(cal.distance_sigma(d, 2.0), rel=0.05)


def test_bad_fit_is_rejected():
    with pytest.raises(ValueError, match="alpha"):
        Eq2Calibration(alpha=-1.0)

import numpy as np
import pytest

from gasswarm.core.local_frame import LocalFrame


def test_round_trip_and_scale():
    f = LocalFrame(-35.363261, 149.165230, 584.0)
    lat, lon, alt = f.to_geodetic(100.0, -50.0, -10.0)
    np.testing.assert_allclose(f.to_ned(lat, lon, alt), [100.0, -50.0, -10.0], atol=1e-6)
    n, e, _ = f.to_ned(-35.363261 + 1e-5, 149.165230, 584.0)
    assert n == pytest.approx(1.109, abs=0.002) and abs(e) < 1e-6


@pytest.mark.parametrize("origin", [(-35.363261, 149.165230, 584.0), (47.397742, 8.545594, 488.0),
                                    (0.0, 0.0, 0.0), (78.2, 15.6, 10.0)])
def test_fast_to_ned_agrees_with_pymap3d(origin):
    import pymap3d

    f = LocalFrame(*origin)
    rng = np.random.default_rng(0)
    for _ in range(50):
        lat = origin[0] + rng.uniform(-0.01, 0.01)
        lon = origin[1] + rng.uniform(-0.01, 0.01)
        alt = origin[2] + rng.uniform(-50, 150)
        expected = pymap3d.geodetic2ned(lat, lon, alt, *origin)
        np.testing.assert_allclose(f.to_ned(lat, lon, alt), expected, atol=1e-4)


@pytest.mark.parametrize("origin", [(-35.363261, 149.165230, 584.0), (47.397742, 8.545594, 488.0),
                                    (0.0, 0.0, 0.0), (78.2, 15.6, 10.0), (-89.99, -120.0, 2800.0)])
def test_fast_to_geodetic_agrees_with_pymap3d(origin):
    import pymap3d

    f = LocalFrame(*origin)
    rng = np.random.default_rng(1)
    for _ in range(200):
        ned = rng.uniform([-2000, -2000, -500], [2000, 2000, 50])
        lat, lon, alt = f.to_geodetic(*ned)
        exp_lat, exp_lon, exp_alt = pymap3d.ned2geodetic(*ned, *origin)
        # 1e-9 degrees is 0.1 mm on the ground
        assert lat == pytest.approx(exp_lat, abs=1e-9) and alt == pytest.approx(exp_alt, abs=1e-4)
        assert (lon - exp_lon + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9 / max(np.cos(np.radians(lat)), 1e-3))
        np.testing.assert_allclose(f.to_ned(lat, lon, alt), ned, atol=1e-4)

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

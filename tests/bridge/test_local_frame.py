import numpy as np
import pytest

from gasswarm.bridge.local_frame import LocalFrame


def test_round_trip_and_scale():
    f = LocalFrame(-35.363261, 149.165230, 584.0)
    lat, lon, alt = f.to_geodetic(100.0, -50.0, -10.0)
    np.testing.assert_allclose(f.to_ned(lat, lon, alt), [100.0, -50.0, -10.0], atol=1e-6)
    n, e, _ = f.to_ned(-35.363261 + 1e-5, 149.165230, 584.0)
    assert n == pytest.approx(1.109, abs=0.002) and abs(e) < 1e-6

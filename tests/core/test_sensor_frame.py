import numpy as np
import pytest

from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry


@pytest.mark.parametrize("n", [3, 4, 6, 10, 500])
def test_ring_basis_sums_to_zero(n):
    g = SensorGeometry.ring(n, 0.3)
    assert g.count == n
    assert np.linalg.norm(g.basis_sum_m) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(g.positions_body_m, axis=1), 0.3)


def test_rotation_to_ned_follows_yaw():
    g = SensorGeometry([[1.0, 0.0], [0.0, 1.0]])  # forward, right
    east_facing = g.rotate_to_ned(np.pi / 2)
    np.testing.assert_allclose(east_facing, [[0.0, 1.0], [-1.0, 0.0]], atol=1e-12)  # forward -> east, right -> south
    np.testing.assert_allclose(g.positions_ned_m(np.array([10.0, 20.0]), 0.0), [[11.0, 20.0], [10.0, 21.0]])


def test_frame_is_immutable_and_checked():
    g = SensorGeometry.ring(3, 0.2)
    f = SensorFrame(1.0, np.ones(3), np.ones(3) * 2, [True, False, True], g)
    assert f.valid_count == 2 and f.mean_valid() == 2.0
    with pytest.raises(ValueError):
        f.values[0] = 5.0
    with pytest.raises(ValueError, match="shape"):
        SensorFrame(1.0, np.ones(4), np.ones(4), np.ones(4, bool), g)
    with pytest.raises(ValueError, match="shape"):
        SensorGeometry(np.ones((3, 3)))

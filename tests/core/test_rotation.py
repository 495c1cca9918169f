import numpy as np

from gasswarm.core.rotation import body_to_ne, ring_directions, unit_vectors, yaw_matrix


def test_ring_directions_start_at_north_and_turn_towards_east():
    np.testing.assert_allclose(ring_directions(4), [[1, 0], [0, 1], [-1, 0], [0, -1]], atol=1e-12)
    np.testing.assert_allclose(ring_directions(2, np.pi / 2), [[0, 1], [0, -1]], atol=1e-12)


def test_body_forward_is_east_at_yaw_90_and_right_is_south():
    np.testing.assert_allclose(body_to_ne([[1.0, 0.0], [0.0, 1.0]], np.pi / 2), [[0, 1], [-1, 0]], atol=1e-12)
    np.testing.assert_allclose(body_to_ne([3.0, 4.0], 0.3), yaw_matrix(0.3) @ [3.0, 4.0])


def test_unit_vectors_keep_the_batch_shape():
    assert unit_vectors(np.zeros((5, 3))).shape == (5, 3, 2)

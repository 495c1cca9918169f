import numpy as np
import pytest

from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.sensors.simulated_array import SimulatedSensorArray
from gasswarm.fields.plumes import SqrtDistancePlume
from tests.helpers import state_at


def test_samples_the_plume_at_each_sensor_position_with_yaw():
    plume = SqrtDistancePlume()
    g = SensorGeometry([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    arr = SimulatedSensorArray(g, plume)
    frame = arr.read(state_at(10.0, 0.0, yaw_rad=np.pi / 2), time_s=3.0)
    # yawed to east: forward sensor at (10, 1), right sensor at (9, 0) (south)
    expected = plume.concentration(np.array([[10, 1], [10, -1], [9, 0], [11, 0]], dtype=float))
    np.testing.assert_allclose(frame.values, expected)
    assert frame.time_s == 3.0 and frame.valid.all()


def test_noise_is_seeded_and_has_the_configured_sigma():
    plume = SqrtDistancePlume()
    g = SensorGeometry.ring(6, 0.25)
    a = SimulatedSensorArray(g, plume, 2.0, np.random.default_rng(1))
    b = SimulatedSensorArray(g, plume, 2.0, np.random.default_rng(1))
    clean = SimulatedSensorArray(g, plume).read(state_at(20, 5), 0).values
    fa = [a.read(state_at(20, 5), 0).values for _ in range(2000)]
    fb = [b.read(state_at(20, 5), 0).values for _ in range(2000)]
    np.testing.assert_array_equal(fa, fb)
    assert np.std(np.array(fa) - clean) == pytest.approx(2.0, rel=0.03)


def test_negative_noise_is_rejected():
    with pytest.raises(ValueError, match="noise_sigma"):
        SimulatedSensorArray(SensorGeometry.ring(3, 0.1), SqrtDistancePlume(), -1.0)

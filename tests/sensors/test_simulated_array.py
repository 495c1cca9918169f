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


def test_a_mox_array_that_deconvolves_reads_the_gas_it_flies_into_not_the_lagging_sensor():
    from gasswarm.fields.mox_sensor import MoxDeconvolver, MoxSensorModel

    plume = SqrtDistancePlume()
    g = SensorGeometry.ring(4, 0.2)
    lagging = SimulatedSensorArray(g, plume, dynamics=MoxSensorModel())
    inverted = SimulatedSensorArray(g, plume, dynamics=MoxSensorModel())
    inverted.deconvolver = MoxDeconvolver(window_s=1.0)
    truth = SimulatedSensorArray(g, plume).read(state_at(5, 0), 0.0).values
    for k in range(31):  # 3 s at 10 Hz hovering in the plume from a clean start
        slow, fast = lagging.read(state_at(5, 0), 0.1 * k), inverted.read(state_at(5, 0), 0.1 * k)
    assert np.all(slow.values < 0.7 * truth)  # the sensor itself: two thirds of the way after one tau
    np.testing.assert_allclose(fast.values, truth, rtol=0.1)
    assert fast.valid.all() and np.array_equal(fast.raw, slow.raw)  # raw stays what the sensor said


def test_a_deconvolving_array_does_not_fold_a_refused_reading_into_its_slope():
    from gasswarm.fields.mox_sensor import MoxDeconvolver
    from gasswarm.sensors.sensor_array import SensorArray

    class Board(SensorArray):  # a board whose validator refuses sensor 1 for a while (warming up)
        def _sample(self, state, time_s):
            warming = 1.0 <= time_s < 2.0
            return np.array([10.0, 2.0 if warming else 10.0]), np.array([True, not warming])

    board = Board(SensorGeometry.ring(2, 0.1))
    board.deconvolver = MoxDeconvolver(window_s=1.0)
    frames = {round(0.25 * k, 2): board.read(state_at(0, 0), 0.25 * k) for k in range(20)}
    assert not frames[1.5].valid[1] and frames[1.5].valid[0]
    # back at 2.0 s, the refused 2.0 would make a slope of 8 per s: 10 + 2.96 x 8 = 33.7, a hit
    assert not frames[2.5].valid[1]
    assert frames[3.5].valid[1] and frames[3.5].values[1] == pytest.approx(10.0)
    assert all(f.values[0] == pytest.approx(10.0) and f.valid[0] for f in frames.values())

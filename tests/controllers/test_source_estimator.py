import numpy as np
import pytest

from gasswarm.core.calibration import Eq2Calibration
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.sensors.simulated_array import SimulatedSensorArray
from gasswarm.core.batch import BatchObservation
from gasswarm.controllers.source_estimator import SourceEstimatorController
from gasswarm.controllers.vector_sum import VectorSumController
from gasswarm.batchsim.rollout import rollout
from gasswarm.batchsim.simulator import BatchSimulator
from gasswarm.fields.plumes import SqrtDistancePlume

from tests.helpers import state_at


def observe(ctl, plume, pos, layout):
    values = plume.concentration(np.array(pos)[None, None, None, :] + layout)
    return ctl.decide_batch(BatchObservation(values, np.ones(values.shape, bool), layout[None, None], np.array(pos)[None, None], 1.0))


def test_noise_free_readings_along_a_bent_path_locate_the_source():
    plume = SqrtDistancePlume(source_ne_m=(7.0, -4.0))
    layout = SensorGeometry.ring(3, 0.05).positions_body_m
    ctl = SourceEstimatorController(plume.fit)
    for pos in ([30.0, 20.0], [29.0, 20.0], [28.0, 20.5], [27.5, 21.5]):
        observe(ctl, plume, pos, layout)
    np.testing.assert_allclose(ctl.estimate[0, 0], [7.0, -4.0], atol=1e-3)


def test_a_straight_path_and_its_mirror_are_resolved_by_turning():
    """Readings along a straight line fit the source and its reflection equally; flying to the
    estimate bends the path and the right one wins."""
    plume = SqrtDistancePlume(source_ne_m=(0.0, 0.0))
    layout = SensorGeometry.ring(3, 0.025).positions_body_m
    sim = BatchSimulator(plume, np.array([[[30.0, 30.0]]]), layout, noise_sigma=2.0, rng=np.random.default_rng(8))
    result = rollout(sim, SourceEstimatorController(plume.fit), 80)
    assert result.final_distance_m[0, 0] < 0.3


def test_beats_vector_sum_five_fold_at_three_noisy_sensors():
    """The issue's target on a small budget: N = 3, sigma = 2, 50 m start, 100 steps."""
    plume = SqrtDistancePlume()
    layout = SensorGeometry.ring(3, 0.025).positions_body_m
    start = 50 * np.array([np.cos(np.radians(30)), np.sin(np.radians(30))])
    results = {}
    for name, ctl in (("vs", VectorSumController(SensorGeometry(layout))), ("ste", SourceEstimatorController(plume.fit))):
        sim = BatchSimulator(plume, np.broadcast_to(start, (40, 1, 2)).copy(), layout, noise_sigma=2.0,
                             rng=np.random.default_rng(0))
        results[name] = rollout(sim, ctl, 100)
    assert results["ste"].final_distance_m.mean() <= results["vs"].final_distance_m.mean() / 5
    assert results["ste"].path_efficiency.mean() >= 0.8


def test_clipped_readings_are_ignored():
    cal = Eq2Calibration()
    ctl = SourceEstimatorController(cal)
    layout = SensorGeometry.ring(3, 0.1).positions_body_m
    values = np.full((1, 1, 3), cal.gamma - 50.0)  # below the fit: 'beyond beta', no information
    cmd = ctl.decide_batch(BatchObservation(values, np.ones((1, 1, 3), bool), layout[None, None], np.zeros((1, 1, 2)), 1.0))
    assert cmd.hold.all() and not ctl.has_estimate.any()


def test_scalar_decide_flies_one_vehicle_and_finishes():
    plume = SqrtDistancePlume(source_ne_m=(0.0, 0.0))
    g = SensorGeometry.ring(3, 0.1)
    arr = SimulatedSensorArray(g, plume, 2.0, np.random.default_rng(2))
    ctl = SourceEstimatorController(plume.fit, speed_mps=2.0, approach_gain_per_s=1.0, arrive_m=0.2)
    pos, t = np.array([20.0, -25.0]), 0.0
    for _ in range(600):
        state = state_at(*pos, yaw_rad=0.4)
        cmd = ctl.decide(arr.read(state, t), state)
        if cmd.done:
            break
        pos = pos + 0.1 * np.array(cmd.vel_ne_mps)
        t += 0.1
    assert cmd.done and cmd.outcome == "source_found"
    assert np.linalg.norm(pos) < 0.4


def test_rejects_bad_settings():
    with pytest.raises(ValueError):
        SourceEstimatorController(Eq2Calibration(), speed_mps=0.0)

import numpy as np
import pytest

from gasswarm.fields.mox_sensor import TGS2620_DECAY_S, TGS2620_RISE_S, MoxSensorModel


def test_step_response_matches_the_analytic_first_order_lag():
    mox = MoxSensorModel()
    dt = 0.05
    t = np.arange(1, 401) * dt
    rise = np.array([mox.update(100.0, dt) for _ in t])
    np.testing.assert_allclose(rise, 100.0 * (1 - np.exp(-t / TGS2620_RISE_S)), rtol=1e-9)
    top = rise[-1]
    fall = np.array([mox.update(0.0, dt) for _ in t])
    np.testing.assert_allclose(fall, top * np.exp(-t / TGS2620_DECAY_S), rtol=1e-9)


def test_rise_is_faster_than_decay_and_works_on_arrays():
    mox = MoxSensorModel(tau_rise_s=1.0, tau_decay_s=10.0)
    y = mox.update(np.array([10.0, 0.0]), 1.0)
    assert y[0] == pytest.approx(10 * (1 - np.exp(-1)))
    mox.reset(np.array([10.0, 10.0]))
    y = mox.update(np.array([0.0, 20.0]), 1.0)
    assert y[0] == pytest.approx(10 * np.exp(-0.1)) and y[1] == pytest.approx(10 + 10 * (1 - np.exp(-1)))


def test_noise_is_seeded():
    a = MoxSensorModel(noise_sigma=1.0, rng=np.random.default_rng(0)).update(np.zeros(5), 0.1)
    b = MoxSensorModel(noise_sigma=1.0, rng=np.random.default_rng(0)).update(np.zeros(5), 0.1)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError):
        MoxSensorModel(tau_rise_s=0.0)

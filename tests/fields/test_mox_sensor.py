import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gasswarm.fields.mox_sensor import TGS2620_DECAY_S, TGS2620_RISE_S, MoxDeconvolver, MoxSensorModel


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


def _through_the_sensor(exposure: np.ndarray, dt: float) -> np.ndarray:
    mox = MoxSensorModel()
    return np.array([mox.update(x, dt) for x in exposure])


def test_the_inverse_reads_a_step_of_gas_a_window_after_it_came_and_nothing_once_it_has_gone():
    dt, inverse = 0.05, MoxDeconvolver(window_s=1.0)
    t = np.arange(600) * dt
    exposure = np.where((t >= 5.0) & (t < 15.0), 100.0, 0.0)  # 10 s of gas, then 15 s of none
    reading = _through_the_sensor(exposure, dt)
    estimate = np.array([inverse.update(y, ti) for y, ti in zip(reading, t)])
    # the sensor itself is still far below the gas after a second, and reads high long after it
    assert reading[int(6.0 / dt)] < 30.0 and reading[int(20.0 / dt)] > 35.0
    # the inverse: within 25 % of the gas a window after it came (the slope's mean over the
    # window lags by half of it), and near nothing a window after it went
    late = (t >= 6.0) & (t < 15.0)
    np.testing.assert_allclose(estimate[late], 100.0, rtol=0.25)
    assert np.all(estimate[(t >= 16.0)] < 5.0)
    assert np.all(estimate[t < 5.0] == 0.0)


def test_the_inverse_noise_is_its_noise_gain_times_the_readings():
    rng = np.random.default_rng(1)
    dt, sigma = 0.25, 0.5
    for window_s in (1.0, 2.0):
        inverse = MoxDeconvolver(window_s=window_s)
        level = 50.0  # a steady reading: what moves the estimate is the noise alone
        out = np.array([inverse.update(level + rng.normal(0.0, sigma, 64), k * dt) for k in range(400)])[20:]
        # the rising half of the noise is scaled by tau_rise, the falling half by tau_decay: the
        # rising half is what a threshold above the level meets
        above = out[out > level] - level
        assert np.sqrt(np.mean(above ** 2)) == pytest.approx(inverse.noise_gain * sigma, rel=0.2)
    assert MoxDeconvolver(window_s=2.0).lag_s == 1.0


def test_the_inverse_passes_readings_on_as_read_until_they_span_a_window():
    rng = np.random.default_rng(2)
    inverse, noisy = MoxDeconvolver(window_s=2.0), 50.0 + rng.normal(0.0, 0.5, (9, 64))
    # a slope over one tick of 0.25 s is the noise times 12: no false hit from the first ticks
    for k in range(8):
        np.testing.assert_array_equal(inverse.update(noisy[k], 0.25 * k), noisy[k])
    assert not np.array_equal(inverse.update(noisy[8], 2.0), noisy[8])  # a whole window: the inverse


def test_the_inverse_starts_again_when_time_runs_back_or_jumps_or_the_array_changes():
    inverse = MoxDeconvolver(window_s=1.0)
    inverse.update(np.zeros(3), 0.0)
    inverse.update(np.full(3, 5.0), 0.5)
    assert inverse.update(np.full(3, 10.0), 1.0)[0] > 10.0  # rising: more than it reads
    np.testing.assert_array_equal(inverse.update(np.full(3, 10.0), 0.1), np.full(3, 10.0))  # back: no slope yet
    inverse.update(np.full(3, 10.0), 1.1)
    # 3 s without a reading (the link lost, between legs): not a slope over the gap
    np.testing.assert_array_equal(inverse.update(np.full(3, 40.0), 4.1), np.full(3, 40.0))
    np.testing.assert_array_equal(inverse.update(np.full(4, 7.0), 4.2), np.full(4, 7.0))  # four sensors now
    with pytest.raises(ValueError, match="window"):
        MoxDeconvolver(window_s=0.0)


def test_a_sensor_not_valid_in_the_window_is_not_known_until_a_window_has_passed():
    inverse, t = MoxDeconvolver(window_s=1.0), np.arange(0, 4.0, 0.25)
    out = [inverse.update(np.array([10.0, np.nan if 1.0 <= ti < 1.5 else 10.0]), ti) for ti in t]
    known = np.array([np.isfinite(o[1]) for o in out])
    assert known[t < 1.0].all() and not known[(t >= 1.0) & (t < 2.5)].any() and known[t >= 2.5].all()
    assert all(o[0] == pytest.approx(10.0) for o in out)  # the other sensor: steady, read as it is
    assert out[-1][1] == pytest.approx(10.0)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 1e4), st.floats(1e-3, 2.0)), min_size=1, max_size=40),
       st.floats(0.1, 5.0))
def test_the_inverse_of_finite_readings_is_a_finite_level_never_below_zero(readings, window_s):
    inverse, t = MoxDeconvolver(window_s=window_s), 0.0
    for value, dt in readings:
        t += dt
        x = inverse.update(np.array([value, value / 2]), t)
        assert np.all(np.isfinite(x)) and np.all(x >= 0.0)

import numpy as np

from gasswarm.bridge.link.velocity_bias import VelocityBias


def feed(est, seconds, vel_true, vel_reported, start_s=0.0, pos=None, rate_hz=10.0):
    pos = np.zeros(2) if pos is None else pos
    for k in range(int(seconds * rate_hz)):
        t = start_s + k / rate_hz
        est.update(t, pos, np.asarray(vel_reported, dtype=float))
        pos = pos + np.asarray(vel_true, dtype=float) / rate_hz
    return pos


def test_a_velocity_estimate_off_the_position_track_is_measured():
    """PX4 SIH: told to hold, it reported 0.03 m/s and its positions crept 0.22 m/s."""
    est = VelocityBias(tau_s=3.0)
    feed(est, 20.0, vel_true=[0.0, -0.22], vel_reported=[0.0, 0.03])
    np.testing.assert_allclose(est.bias_ne_mps, [0.0, -0.25], atol=0.01)


def test_agreeing_estimates_give_no_bias_and_a_position_jump_is_not_one():
    est = VelocityBias(tau_s=3.0)
    pos = feed(est, 10.0, vel_true=[1.0, 0.5], vel_reported=[1.0, 0.5])
    np.testing.assert_allclose(est.bias_ne_mps, [0.0, 0.0], atol=1e-9)
    feed(est, 3.0, vel_true=[1.0, 0.5], vel_reported=[1.0, 0.5], start_s=10.0, pos=pos + np.array([3.0, 0.0]))
    assert np.hypot(*est.bias_ne_mps) < 0.05 and est.rejected > 0  # an estimator reset


def test_a_gap_or_a_reboot_starts_the_window_again():
    est = VelocityBias(tau_s=3.0)
    feed(est, 10.0, vel_true=[0.3, 0.0], vel_reported=[0.0, 0.0])
    before = est.bias_ne_mps.copy()
    # rebooted: boot time from 0 again, the position elsewhere; no window spans the two
    feed(est, 0.3, vel_true=[0.3, 0.0], vel_reported=[0.0, 0.0], start_s=0.0, pos=np.array([50.0, 0.0]))
    np.testing.assert_allclose(est.bias_ne_mps, before)

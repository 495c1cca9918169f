"""What the setpoint stream sends: after the velocity-bias correction the setpoint still keeps
the envelope's hard bounds, and a stop is sent as a stop (issue 23, finding 9)."""

import numpy as np
import pytest

from gasswarm.bridge.link.settings import LinkSettings
from gasswarm.mavlink.flavours import PX4
from tests.bridge.link.helpers import feed, heartbeat, link_hearing, position


def walking_gps_link():
    """A link whose vehicle reports no velocity while its GPS walks south at 0.95 m/s (a slow
    glitch the bias estimator takes for a bias), with the setpoints it sends captured."""
    link, clock = link_hearing(velocity_bias_tau_s=1.0, max_speed_mps=5.0, max_climb_mps=1.5)
    feed(link, 1, heartbeat(armed=True))
    for k in range(60):  # 6 s at 10 Hz
        clock.t += 0.1
        feed(link, 1, position(-0.095 * k, 0.0, boot_ms=1000 + 100 * k))
    link.flavour = PX4
    sent = []
    link._send = lambda fn, *args: sent.append(np.array(args[8:11])) if fn.startswith("set_position") else None
    return link, clock, sent


def test_the_bias_correction_never_takes_a_setpoint_past_max_speed():
    link, clock, sent = walking_gps_link()
    assert np.hypot(*link._bias.bias_ne_mps) > 0.8  # taken for a bias
    link.command_velocity(np.array([5.0, 0.0, -3.0]))
    link._send_setpoint(clock.now())
    assert np.hypot(*sent[-1][:2]) == pytest.approx(5.0) and abs(sent[-1][2]) == pytest.approx(1.5)  # before: 5.95


def test_a_stop_is_sent_as_a_stop():
    link, clock, sent = walking_gps_link()
    link.command_velocity(np.zeros(3))
    link._send_setpoint(clock.now())
    np.testing.assert_array_equal(sent[-1], [0.0, 0.0, 0.0])  # before: [0.95, 0, 0]
    link.command_velocity(np.array([2.0, 0.0, 0.0]))
    clock.t += 1.0  # older than command_max_age_s: the watchdog's stop
    link._send_setpoint(clock.now())
    np.testing.assert_array_equal(sent[-1], [0.0, 0.0, 0.0])
    assert LinkSettings().max_speed_mps is None  # a bare link is bounded only by what it is given


def test_a_non_finite_velocity_leaves_as_a_stop_whoever_asked():
    link, clock, sent = walking_gps_link()
    for bad in ([float("nan"), 0.0, 0.0], [float("inf"), 0.0, 0.0], [0.0, 0.0, float("-inf")]):
        link.command_velocity(np.array(bad))
        link._send_setpoint(clock.now())
        np.testing.assert_array_equal(sent[-1], [0.0, 0.0, 0.0])

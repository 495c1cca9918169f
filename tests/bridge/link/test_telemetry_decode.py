"""What the link makes of single telemetry messages (no socket: decoded messages handed to it)."""

import math

import numpy as np
import pytest

from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.dialect import mavlink
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.core.clock import ScaledClock

M = mavlink
HOME = LocalFrame(-35.363261, 149.165230, 584.0)


class Feed:
    def __init__(self):
        self.link = MavlinkVehicle("v", "udpin:127.0.0.1:0", 1, HOME, ScaledClock(1.0), log=lambda m: None)
        self._tx, self._rx = M.MAVLink(None, srcSystem=1, srcComponent=1), M.MAVLink(None)

    def send(self, msg):
        (parsed,) = self._rx.parse_buffer(msg.pack(self._tx))
        self.link._on_message(parsed)

    def position(self, alt_m=589.0, rel_m=5.0, boot_ms=1000):
        lat, lon = int(HOME.lat_deg * 1e7), int(HOME.lon_deg * 1e7)
        self.send(self._tx.global_position_int_encode(boot_ms, lat, lon, int(alt_m * 1000), int(rel_m * 1000),
                                                      0, 0, 0, 0))

    def attitude(self, yaw, yawspeed=0.0):
        self.send(self._tx.attitude_encode(1000, 0.0, 0.0, yaw, 0.0, 0.0, yawspeed))


def test_yaw_is_unknown_until_the_first_attitude_and_nan_is_refused():
    f = Feed()
    f.position()
    s = f.link.state()
    assert math.isnan(s.yaw_rad) and s.yaw_age_s(0.0) == math.inf  # before: 0.0 as if valid
    f.attitude(math.nan)
    assert f.link.counters.bad_attitude == 1 and math.isnan(f.link.state().yaw_rad)
    f.attitude(math.pi)
    s = f.link.state()
    assert s.yaw_rad == pytest.approx(math.pi) and s.yaw_age_s(f.link.clock.now()) < 0.5


def test_yaw_is_extrapolated_by_its_rate():
    f = Feed()
    f.position()
    f.attitude(0.5, yawspeed=0.2)
    s = f.link.state()
    later = s.extrapolated(s.yaw_time_s + 1.0)
    assert later.yaw_rad == pytest.approx(0.7, abs=1e-6)


def test_height_above_home_ignores_jumps_of_relative_alt():
    """PX4 SIH: relative_alt jumps by up to 1.5 m in one report in seven, alt does not."""
    f = Feed()
    rng = np.random.default_rng(0)
    heights = []
    for k in range(60):
        rel = 5.0 + (1.5 if rng.random() < 0.15 else 0.0)
        f.position(alt_m=589.0, rel_m=rel, boot_ms=1000 + 100 * k)
        heights.append(f.link.state().alt_rel_m)
    assert max(abs(h - 5.0) for h in heights[10:]) < 0.01

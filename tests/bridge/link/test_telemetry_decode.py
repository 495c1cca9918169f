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

    def heartbeat(self, armed):
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        self.send(self._tx.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, base, 0, M.MAV_STATE_ACTIVE))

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


def test_in_flight_the_height_counts_from_the_ground_where_it_armed():
    """PX4 sets home again at arming, and in flight PX4 SIH's relative_alt jumps often enough
    that a median of it ran 0.2-0.5 m high (a take-off waited at 4.4 of 5 m until it timed out).
    From arming to disarming the height is alt less the altitude reported on the ground."""
    f = Feed()
    f.heartbeat(armed=False)
    for k in range(20):  # on the ground: alt 584.5, an old home 1.6 m below (its EKF wandered)
        f.position(alt_m=584.5, rel_m=1.6, boot_ms=1000 + 100 * k)
    assert f.link.state().alt_rel_m == pytest.approx(1.6, abs=0.01)  # what the autopilot says, disarmed
    f.heartbeat(armed=True)
    assert f.link._home_amsl_m == pytest.approx(584.5, abs=0.01)  # a take-off counts from here at once
    rng = np.random.default_rng(1)
    for k in range(60):  # hovering 5 m up; relative_alt (against PX4's new home) jumps half the time
        f.position(alt_m=589.5, rel_m=5.0 + (rng.choice([-1.5, 1.0]) if rng.random() < 0.5 else 0.0),
                   boot_ms=3000 + 100 * k)
        assert f.link.state().alt_rel_m == pytest.approx(5.0, abs=0.01)
    f.heartbeat(armed=False)  # landed: home from the reports again
    for k in range(20):
        f.position(alt_m=584.6, rel_m=0.0, boot_ms=9000 + 100 * k)
    assert f.link.state().alt_rel_m == pytest.approx(0.0, abs=0.01)


def test_a_flood_of_one_statustext_is_logged_once_per_period_with_its_repeats_counted():
    """A PX4 on a router that relays the others' ODOMETRY repeats one text hundreds of times a
    second: logged once per STATUSTEXT_REPEAT_S, not once each (the log's writes blocked a
    bridge whose stderr pipe was full, and its control loop stalled)."""
    from gasswarm.bridge.link.telemetry import STATUSTEXT_REPEAT_S

    f, logged = Feed(), []
    f.link.log = logged.append
    now = [100.0]
    f.link.clock.now = lambda: now[0]
    for _ in range(500):
        f.send(f._tx.statustext_encode(M.MAV_SEVERITY_WARNING, b"ODOMETRY: estimator_type 8 unsupported"))
    f.send(f._tx.statustext_encode(M.MAV_SEVERITY_INFO, b"Takeoff detected"))
    now[0] += STATUSTEXT_REPEAT_S + 0.1
    f.send(f._tx.statustext_encode(M.MAV_SEVERITY_WARNING, b"ODOMETRY: estimator_type 8 unsupported"))
    texts = [m for m in logged if "autopilot says" in m]
    assert texts == ["v: autopilot says: ODOMETRY: estimator_type 8 unsupported",
                     "v: autopilot says: Takeoff detected",
                     f"v: autopilot says: ODOMETRY: estimator_type 8 unsupported (and 499 times more in the "
                     f"{STATUSTEXT_REPEAT_S:g} s before)"]
    assert len(f.link.counters.statustexts) == 50  # every one kept (bounded) for a refusal's reason


def test_a_command_ack_for_another_station_is_not_ours():
    """Behind a router that joins every bridge and drone, a drone's answer to another bridge
    (or a GCS) reaches this link too: only one addressed to its own sysid and compid (or to
    nobody: 0) answers its command."""
    from gasswarm.bridge.link.settings import per_drone_component

    f = Feed()
    mine = f.link.settings.gcs_compid
    for target, counted in [((255, per_drone_component(7)), False), ((254, mine), False), ((255, mine), True),
                            ((0, 0), True)]:
        before = f.link._acks.get(M.MAV_CMD_DO_SET_MODE, (0, 0))[0]
        f.send(f._tx.command_ack_encode(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_ACCEPTED, 0, 0, *target))
        assert f.link._acks.get(M.MAV_CMD_DO_SET_MODE, (0, 0))[0] == before + counted, target
    assert per_drone_component(1) != per_drone_component(2) and per_drone_component(76) == per_drone_component(1)


def test_landed_is_the_land_detectors_where_the_autopilot_reports_one():
    """PX4 SIH reads 0.5-1.6 m above home on the ground after a landing: its own land detector
    (EXTENDED_SYS_STATE) says landed, the height alone would not; without one, the height does."""
    f = Feed()
    f.heartbeat(armed=False)
    f.position(alt_m=585.2, rel_m=1.2)
    assert f.link.state().on_ground is None and not f.link.state().landed  # 1.2 m up: not by height
    f.send(f._tx.extended_sys_state_encode(M.MAV_VTOL_STATE_MC, M.MAV_LANDED_STATE_ON_GROUND))
    s = f.link.state()
    assert s.on_ground is True and s.landed and s.extrapolated(s.time_s + 0.5).landed
    f.send(f._tx.extended_sys_state_encode(M.MAV_VTOL_STATE_MC, M.MAV_LANDED_STATE_LANDING))
    assert f.link.state().on_ground is False and not f.link.state().landed
    f.send(f._tx.extended_sys_state_encode(M.MAV_VTOL_STATE_MC, M.MAV_LANDED_STATE_UNDEFINED))
    assert f.link.state().on_ground is None
    f.send(f._tx.extended_sys_state_encode(M.MAV_VTOL_STATE_MC, M.MAV_LANDED_STATE_ON_GROUND))
    f.heartbeat(armed=True)
    assert not f.link.state().landed  # armed on the ground is not landed: it may take off

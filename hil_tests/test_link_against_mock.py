"""MavlinkVehicle (pymavlink) against the mock autopilot over real loopback sockets."""

import socket
import threading
import time

import numpy as np
import pytest

from gasswarm.mavlink.flavours import ARDUPILOT
from gasswarm.mavlink.dialect import mavlink
from gasswarm.bridge.link.command_protocol import VEHICLE_TIME_SLACK
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.settings import LinkSettings
from gasswarm.bridge.link.vehicle_link import CommandRefused, LinkTimeout
from gasswarm.core.clock import ScaledClock
from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN
from hil_tests.helpers import link_to

M = mavlink


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_full_flight_moves_the_commanded_way(mock_factory, flavour):
    mock = mock_factory(flavour, spawn_ne_m=[(10.0, -20.0)])
    link = link_to(mock)
    try:
        assert link.flavour.name == flavour
        link.prepare_flight(5.0)
        s0 = link.state()
        np.testing.assert_allclose(s0.pos_ne_m, [10.0, -20.0], atol=0.2)  # shared frame from GLOBAL_POSITION_INT
        assert s0.alt_rel_m >= 4.75 and link.mode == link.flavour.velocity_mode
        clock = link.clock
        end = clock.now() + 4.0
        while clock.now() < end:
            link.command_velocity(np.array([-1.0, 2.0, 0.0]))
            clock.sleep(0.1)
        s1 = link.state()
        moved = s1.pos_ne_m - s0.pos_ne_m
        assert moved[0] < -2.5 and moved[1] > 5.5
        np.testing.assert_allclose(s1.vel_ned_mps[:2], [-1.0, 2.0], atol=0.1)
        assert link.counters.setpoints_sent >= 30  # >= 10 Hz over 4 s, after take-off
        link.land()
        assert not link.armed and link.state().alt_rel_m < 0.05
    finally:
        link.close()


def test_arming_retries_until_ekf_ready_and_shows_the_reason(mock_factory):
    # 1.5 s of wall time before the EKF is ready: a loaded machine must not reach it first
    mock = mock_factory("ardupilot", ekf_ready_s=15.0)
    seen = []
    link = link_to(mock, LinkSettings(arm_retry_s=1.0), log=seen.append)
    try:
        link.set_mode("GUIDED")
        link.arm()
        assert link.armed
        refusals = [m for m in seen if "arming refused" in m]
        assert refusals and "MAV_RESULT_FAILED" in refusals[0] and "PreArm: Need Position Estimate" in refusals[0]
    finally:
        link.close()


def test_arming_gives_up_after_bounded_attempts(mock_factory):
    mock = mock_factory("px4", ekf_ready_s=1000.0)
    link = link_to(mock, LinkSettings(arm_attempts=3, arm_retry_s=0.5))
    try:
        with pytest.raises(CommandRefused) as e:
            link.arm()
        assert e.value.result == "MAV_RESULT_TEMPORARILY_REJECTED"
        assert "position estimate" in str(e.value)
        assert mock.vehicles[0].stats.commands[M.MAV_CMD_COMPONENT_ARM_DISARM] == 3
    finally:
        link.close()


def test_refused_command_names_the_mav_result(mock_factory):
    mock = mock_factory("ardupilot", ekf_ready_s=0.0)
    link = link_to(mock)
    try:
        with pytest.raises(CommandRefused, match="MAV_CMD_NAV_TAKEOFF refused with MAV_RESULT_FAILED"):
            link.takeoff(5.0)  # not armed
    finally:
        link.close()


class SilentAutopilot:
    """A UDP peer that sends heartbeats but never answers a command."""

    def __init__(self, base_mode: int = 0, custom_mode: int = 0):
        self.base_mode, self.custom_mode = base_mode, custom_mode
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.listen.bind(("127.0.0.1", 0))
        self.port = self.listen.getsockname()[1]
        self.listen.close()
        self.mav = M.MAVLink(self, srcSystem=1, srcComponent=1)
        self.stop = threading.Event()
        threading.Thread(target=self._beat, daemon=True).start()

    def write(self, buf):
        self.sock.sendto(buf, ("127.0.0.1", self.port))

    def _beat(self):
        while not self.stop.is_set():
            self.mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, self.base_mode,
                                    self.custom_mode, 0)
            self.stop.wait(0.1)


def test_command_without_ack_times_out_after_bounded_retries():
    peer = SilentAutopilot()
    link = MavlinkVehicle("v", f"udpin:127.0.0.1:{peer.port}", 1, DEFAULT_ORIGIN, ScaledClock(10.0),
                          LinkSettings(ack_timeout_s=1.0, ack_attempts=2), log=lambda m: None)
    try:
        link.connect()
        t0 = time.monotonic()
        with pytest.raises(LinkTimeout, match="no COMMAND_ACK for MAV_CMD_COMPONENT_ARM_DISARM after 2 attempts"):
            link.arm()
        assert time.monotonic() - t0 < 2.0  # 2 x 1 s of vehicle time at speed-up 10
    finally:
        peer.stop.set()
        link.close()


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_a_slowed_autopilot_gets_its_own_seconds_to_take_off(mock_factory, flavour):
    """A lockstep SITL on a busy machine runs slower than the bridge's clock. Here the
    autopilot's time runs at half the bridge's: its take-off (3.3 of its seconds) takes 6.6 of
    the bridge's, past a 5 s timeout on the bridge's clock, inside 5 of the autopilot's."""
    mock = mock_factory(flavour, speedup=5.0)
    port = mock.ports[0]
    link = MavlinkVehicle("v0", port.connection, port.sysid, DEFAULT_ORIGIN, ScaledClock(10.0),
                          LinkSettings(takeoff_timeout_s=5.0), log=lambda m: None)
    try:
        link.connect()
        link.prepare_flight(5.0)
        assert link.state().alt_rel_m >= 4.75
    finally:
        link.close()


def test_a_take_off_that_runs_out_says_where_it_got_to(mock_factory):
    """The mode in the message is the last HEARTBEAT's (1 Hz): the 2 s timeout, at speed-up 2,
    leaves room for one after the take-off began even when a busy machine delays it (with 1 s
    at speed-up 10 a CI run read the HOLD from before the take-off)."""
    mock = mock_factory("px4", speedup=2.0)
    port = mock.ports[0]
    link = MavlinkVehicle("v0", port.connection, port.sysid, DEFAULT_ORIGIN, ScaledClock(mock.clock.speedup),
                          LinkSettings(takeoff_timeout_s=2.0), log=lambda m: None)
    try:
        link.connect()
        with pytest.raises(LinkTimeout, match=r"take-off altitude 5 m not reached within 2 s of the autopilot's time "
                                              r"\(at \d+\.\d m above home, mode TAKEOFF, armed\)"):
            link.prepare_flight(5.0)
    finally:
        link.close()


def test_an_autopilot_whose_time_stands_still_still_times_out():
    """Armed, heartbeats coming, but no message with a boot time: the autopilot's clock does
    not advance, so the wait is bounded by the bridge's (VEHICLE_TIME_SLACK times the timeout)."""
    # armed in LAND: landing (armed in STABILIZE, a pilot's mode, the wait would end at once)
    peer = SilentAutopilot(base_mode=M.MAV_MODE_FLAG_SAFETY_ARMED | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                           custom_mode=ARDUPILOT.modes["LAND"])
    link = MavlinkVehicle("v", f"udpin:127.0.0.1:{peer.port}", 1, DEFAULT_ORIGIN, ScaledClock(10.0),
                          LinkSettings(), log=lambda m: None)
    try:
        link.connect()
        assert link.armed
        start = link.clock.now()
        with pytest.raises(LinkTimeout, match="landed and disarmed not reached within 1 s of the autopilot's time"):
            link.wait_disarmed(timeout_s=1.0)
        assert link.clock.now() - start >= 1.0 * VEHICLE_TIME_SLACK
    finally:
        peer.stop.set()
        link.close()


@pytest.mark.parametrize("corrected", [True, False])
def test_a_biased_velocity_estimate_is_taken_out_of_the_setpoints(mock_factory, corrected):
    """PX4 SIH's velocity estimate is off its own position track by 0.2-0.4 m/s: a vehicle told
    to fly north drifted east at the bias. Corrected, it flies the ground velocity asked; the
    state reports ground velocity. A stop stays a stop (the autopilot's own hold), whatever the
    estimate: corrected, a GPS walking at 0.95 m/s sent a stop out as [0.95, 0] (issue 23)."""
    from gasswarm.autopilots.mock.types import MockVehicleParams

    mock = mock_factory("px4", params=MockVehicleParams(ekf_ready_s=1.0, velocity_estimate_error_ne_mps=(0.0, 0.3)))
    port = mock.ports[0]
    link = MavlinkVehicle("v0", port.connection, port.sysid, DEFAULT_ORIGIN, ScaledClock(mock.clock.speedup),
                          LinkSettings(velocity_bias_tau_s=2.0 if corrected else None, max_speed_mps=1.0),
                          log=lambda m: None)
    north = np.array([1.0, 0.0, 0.0])
    try:
        link.connect()
        link.prepare_flight(5.0)
        clock = link.clock
        end = clock.now() + 10.0  # the estimate settles
        while clock.now() < end:
            link.command_velocity(north)
            clock.sleep(0.1)
        p0 = link.state().pos_ne_m
        end = clock.now() + 10.0
        while clock.now() < end:
            link.command_velocity(north)
            clock.sleep(0.1)
        drift_m = abs(float(link.state().pos_ne_m[1] - p0[1]))
        sent = mock.vehicles[0].setpoint.vel_ned_mps
        assert np.hypot(*sent[:2]) <= 1.0 + 1e-6  # the bound holds after the correction too
        if corrected:
            assert drift_m < 0.5, drift_m
            assert link.counters.velocity_bias_max_mps == pytest.approx(0.3, abs=0.05)
            assert abs(link.state().vel_ned_mps[1]) < 0.05  # over the ground, not the estimate
        else:
            assert drift_m > 2.5, drift_m  # 0.3 m/s for 10 s: the bias flies the vehicle
        link.command_velocity(np.zeros(3), send_now=True)
        clock.sleep(0.5)
        np.testing.assert_array_equal(mock.vehicles[0].setpoint.vel_ned_mps[:2], [0.0, 0.0])
    finally:
        link.close()


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_the_take_off_climbs_from_where_it_stands_when_home_moves_at_arming(mock_factory, flavour):
    """PX4 SIH once stopped its take-off 3.4 m up and held: its EKF altitude had wandered 1.6 m on
    the ground, home was set again at arming, and the AMSL take-off altitude had been taken from
    the old home. From the altitude it reports when it takes off, it climbs the 5 m asked."""
    from gasswarm.autopilots.mock.types import MockVehicleParams

    mock = mock_factory(flavour, params=MockVehicleParams(ekf_ready_s=1.0, ekf_alt_offset_m=1.6))
    link = link_to(mock)
    try:
        link.prepare_flight(5.0)  # before: LinkTimeout "at 3.4 m above home, mode HOLD" on PX4
        true_height_m = -float(mock.vehicles[0].dynamics.pos_ned_m[2])
        assert true_height_m == pytest.approx(5.0, abs=0.3)
        assert link.state().alt_rel_m == pytest.approx(true_height_m, abs=0.3)  # from the new home
    finally:
        link.close()


def test_no_heartbeat_is_a_named_timeout():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    link = MavlinkVehicle("ghost", f"udpin:127.0.0.1:{port}", 1, DEFAULT_ORIGIN, ScaledClock(20.0),
                          LinkSettings(heartbeat_timeout_s=2.0), log=lambda m: None)
    try:
        with pytest.raises(LinkTimeout, match="ghost: no HEARTBEAT from sysid 1"):
            link.connect()
    finally:
        link.close()


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_silent_controller_makes_the_stream_send_zero_velocity(mock_factory, flavour):
    """The link's own watchdog: a command older than command_max_age_s is not flown."""
    mock = mock_factory(flavour)
    link = link_to(mock, LinkSettings(command_max_age_s=0.5))
    try:
        link.prepare_flight(5.0)
        link.command_velocity(np.array([3.0, 0.0, 0.0]))  # once, then the controller goes silent
        link.clock.sleep(3.0)
        assert link.counters.stale_commands > 0
        assert abs(link.state().vel_ned_mps[0]) < 0.1
        assert link.mode == link.flavour.velocity_mode  # still streaming: no autopilot failsafe
    finally:
        link.close()

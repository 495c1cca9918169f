"""The mock autopilot's logic, message by message, without sockets (hil_tests/ has the socket side)."""

import math

import numpy as np
import pytest

from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.dialect import VELOCITY_TYPE_MASK, mavlink
from gasswarm.mavlink.flavours import ARDUPILOT, FLAVOURS, PX4
from gasswarm.autopilots.mock.types import MockVehicleParams
from gasswarm.autopilots.mock.vehicle import MockVehicle
from gasswarm.autopilots.dynamics import MultirotorDynamics
from gasswarm.core.response import RESPONSES

M = mavlink
HOME = LocalFrame(-35.363261, 149.165230, 584.0)


class Harness:
    """One MockVehicle, a GCS encoder, and the decoded messages the vehicle sent."""

    def __init__(self, flavour: str, ekf_ready_s: float = 2.0, response: str = "ideal") -> None:
        self.out = []
        self._rx = M.MAVLink(None)
        self.v = MockVehicle(1, FLAVOURS[flavour], HOME, self._collect,
                             MockVehicleParams(ekf_ready_s=ekf_ready_s, response=response))
        self.gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)
        self._parse = M.MAVLink(None)
        self.t = 0.0

    def _collect(self, buf: bytes) -> None:
        self.out.extend(self._rx.parse_buffer(buf) or [])

    def send(self, msg) -> None:
        (parsed,) = self._parse.parse_buffer(msg.pack(self.gcs))
        self.v.handle(parsed, self.t)

    def command(self, cmd: int, *p: float, target: int = 1) -> int | None:
        p = list(p) + [0.0] * (7 - len(p))
        self.out.clear()
        self.send(self.gcs.command_long_encode(target, 1, cmd, 0, *p))
        acks = [m for m in self.out if m.get_type() == "COMMAND_ACK"]
        assert len(acks) <= 1
        return acks[0].result if acks else None

    def velocity(self, vn: float, ve: float, vd: float = 0.0, frame: int = M.MAV_FRAME_LOCAL_NED,
                 mask: int = VELOCITY_TYPE_MASK, pos=(0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        self.send(self.gcs.set_position_target_local_ned_encode(0, 1, 1, frame, mask, *pos, vn, ve, vd,
                                                                0, 0, 0, yaw, 0))

    def run(self, duration_s: float, every=None, dt: float = 0.02) -> None:
        end = self.t + duration_s
        while self.t < end - 1e-9:
            self.t += dt
            if every is not None:
                every()
            self.v.step(self.t)

    def of(self, kind: str):
        return [m for m in self.out if m.get_type() == kind]

    def airborne_guided(self) -> None:
        """Armed, in the velocity mode, 5 m up, setpoints flowing."""
        self.run(self.v.params.ekf_ready_s + 0.1)
        if self.v.flavour is ARDUPILOT:
            assert self.command(M.MAV_CMD_DO_SET_MODE, *ARDUPILOT.mode_params("GUIDED")) == M.MAV_RESULT_ACCEPTED
            assert self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
            assert self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0) == M.MAV_RESULT_ACCEPTED
        else:
            assert self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
            assert self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan,
                                HOME.alt_amsl_m + 5.0) == M.MAV_RESULT_ACCEPTED
        self.run(8.0)
        assert -self.v.dynamics.pos_ned_m[2] == pytest.approx(5.0, abs=0.15)
        if self.v.flavour is PX4:
            assert self.v.mode == "HOLD"
            self.run(1.2, every=lambda: self.velocity(0, 0))
            assert self.command(M.MAV_CMD_DO_SET_MODE, *PX4.mode_params("OFFBOARD")) == M.MAV_RESULT_ACCEPTED


@pytest.fixture(params=["ardupilot", "px4"])
def h(request) -> Harness:
    return Harness(request.param)


def test_every_command_long_is_acked(h):
    assert h.command(M.MAV_CMD_DO_SET_SERVO, 1, 1500) == M.MAV_RESULT_UNSUPPORTED
    assert h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1e5) == M.MAV_RESULT_ACCEPTED
    assert h.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
    assert h.of("AUTOPILOT_VERSION")
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=7) is None  # not for us: no ACK


def test_arming_is_refused_until_the_ekf_is_ready(h):
    result = h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert result == h.v.flavour.refusal_result and not h.v.armed
    texts = [m.text for m in h.of("STATUSTEXT")]
    assert texts and "position" in texts[0].lower()
    h.run(2.1)
    if h.v.flavour is ARDUPILOT:
        h.command(M.MAV_CMD_DO_SET_MODE, *ARDUPILOT.mode_params("GUIDED"))
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED and h.v.armed


def test_heartbeat_carries_the_flavours_encoding(h):
    h.run(1.1)
    hb = h.of("HEARTBEAT")[-1]
    assert hb.autopilot == h.v.flavour.autopilot
    assert hb.custom_mode == h.v.flavour.modes[h.v.mode]
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_ardupilot_streams_only_when_asked_and_withholds_position_until_ekf():
    h = Harness("ardupilot", ekf_ready_s=4.0)
    h.run(3.0)
    assert not h.of("GLOBAL_POSITION_INT") and not h.of("ATTITUDE")
    h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 200_000)  # 5 Hz
    h.run(0.9)
    assert not h.of("GLOBAL_POSITION_INT")  # still no EKF position
    h.out.clear()
    h.run(10.0)
    assert len(h.of("GLOBAL_POSITION_INT")) == pytest.approx(50, abs=1)
    h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, -1)
    h.out.clear()
    h.run(2.0)
    assert not h.of("GLOBAL_POSITION_INT")


def test_px4_streams_by_default():
    h = Harness("px4", ekf_ready_s=0.0)
    h.run(2.0)
    assert len(h.of("GLOBAL_POSITION_INT")) >= 15 and h.of("ATTITUDE") and h.of("SYSTEM_TIME")


def test_ardupilot_takeoff_needs_guided():
    h = Harness("ardupilot", ekf_ready_s=0.0)
    h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert h.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0) == M.MAV_RESULT_FAILED


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_velocity_setpoints_move_the_vehicle(flavour):
    h = Harness(flavour, response="sitl")
    h.airborne_guided()
    start = h.v.dynamics.pos_ned_m.copy()
    h.run(5.0, every=lambda: h.velocity(2.0, -1.0))
    moved = h.v.dynamics.pos_ned_m - start
    # as far as the flavour's calibrated response takes it from a hover, fed the same 2 m/s north, 1 south
    model = MultirotorDynamics.responding_like(RESPONSES[h.v.flavour.name])
    model.pos_ned_m = np.array([0.0, 0.0, -5.0])
    for _ in range(250):
        model.step(np.array([2.0, -1.0, 0.0]), 0.02)
    np.testing.assert_allclose(moved[:2], model.pos_ned_m[:2], atol=0.3)
    assert moved[0] > 2.0 * 5 - 3.0 and moved[1] < -(1.0 * 5 - 1.5)  # at most the lag of PX4 SIH (1.45 s)
    np.testing.assert_allclose(h.v.dynamics.vel_ned_mps, [2.0, -1.0, 0.0], atol=0.1)


def test_ardupilot_stops_after_guid_timeout():
    h = Harness("ardupilot")
    h.airborne_guided()
    h.run(3.0, every=lambda: h.velocity(2.0, 0.0))
    h.run(2.8)  # setpoints have ceased; GUID_TIMEOUT is 3 s
    assert h.v.dynamics.vel_ned_mps[0] == pytest.approx(2.0, abs=0.01)
    h.run(1.5)
    assert abs(h.v.dynamics.vel_ned_mps[0]) < 0.05 and h.v.stats.setpoint_timeouts == 1
    assert h.v.mode == "GUIDED"


def test_px4_offboard_needs_a_warm_stream_and_fails_safe_to_hold():
    h = Harness("px4", ekf_ready_s=0.0)
    h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    h.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, HOME.alt_amsl_m + 5.0)
    h.run(8.0)
    offboard = PX4.mode_params("OFFBOARD")
    assert h.command(M.MAV_CMD_DO_SET_MODE, *offboard) == M.MAV_RESULT_TEMPORARILY_REJECTED  # no stream
    h.run(0.5, every=lambda: h.velocity(0, 0))
    assert h.command(M.MAV_CMD_DO_SET_MODE, *offboard) == M.MAV_RESULT_TEMPORARILY_REJECTED  # 0.5 s < 1 s
    h.run(0.6, every=lambda: h.velocity(0, 0))
    assert h.command(M.MAV_CMD_DO_SET_MODE, *offboard) == M.MAV_RESULT_ACCEPTED
    h.run(2.0, every=lambda: h.velocity(1.5, 0))
    assert h.v.mode == "OFFBOARD" and h.v.dynamics.vel_ned_mps[0] > 1.4
    h.out.clear()
    h.run(0.9)  # COM_OF_LOSS_T = 1 s
    assert h.v.mode == "OFFBOARD"
    h.run(0.3)
    assert h.v.mode == "HOLD" and any("offboard" in m.text for m in h.of("STATUSTEXT"))
    h.run(2.0)
    assert abs(h.v.dynamics.vel_ned_mps[0]) < 0.05


def test_position_setpoint_and_body_frame(h):
    h.airborne_guided()
    pos_only = 0b110111111000  # use x, y, z; ignore velocity, acceleration, yaw, yaw rate
    h.run(10.0, every=lambda: h.velocity(0, 0, mask=pos_only, pos=(4.0, -3.0, -6.0)))
    np.testing.assert_allclose(h.v.dynamics.pos_ned_m, [4.0, -3.0, -6.0], atol=0.1)
    h.v.yaw_rad = math.pi / 2  # facing east: body forward is NED east
    h.run(3.0, every=lambda: h.velocity(1.0, 0.0, frame=M.MAV_FRAME_BODY_NED))
    np.testing.assert_allclose(h.v.dynamics.vel_ned_mps, [0.0, 1.0, 0.0], atol=0.02)


def test_unsupported_frame_is_ignored_and_counted(h):
    h.airborne_guided()
    before = h.v.stats.setpoints_ignored
    h.run(1.0, every=lambda: h.velocity(2.0, 0.0, frame=M.MAV_FRAME_GLOBAL))
    assert h.v.stats.setpoints_ignored > before and abs(h.v.dynamics.vel_ned_mps[0]) < 0.01


def test_land_disarms_on_touchdown(h):
    h.airborne_guided()
    if h.v.flavour is PX4:
        assert h.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan) == M.MAV_RESULT_ACCEPTED
    else:
        assert h.command(M.MAV_CMD_DO_SET_MODE, *ARDUPILOT.mode_params("LAND")) == M.MAV_RESULT_ACCEPTED
    h.run(10.0)
    assert h.v.dynamics.on_ground and not h.v.armed


def test_nan_parameters_do_not_break_the_vehicle(h):
    nan = math.nan
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, nan, nan, nan, nan, nan, nan) is not None
    assert h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, nan, nan) == M.MAV_RESULT_UNSUPPORTED
    assert h.command(M.MAV_CMD_DO_SET_MODE, 1, nan, nan) == M.MAV_RESULT_DENIED
    h.run(1.0)
    assert h.v.stats.errors == 0


def test_reboot_mid_flight_is_silent_then_boots_disarmed_with_streams_forgotten(h):
    h.airborne_guided()
    h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000)
    h.v.reboot(h.t, silent_s=3.0)
    h.out.clear()
    h.run(2.9, every=lambda: h.velocity(1.0, 0.0))
    assert h.out == [] and h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) is None  # deaf and mute
    h.run(0.3)
    beats = h.of("HEARTBEAT")
    assert beats and not beats[-1].base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert h.v.dynamics.on_ground and h.v.stats.reboots == 1
    h.out.clear()
    h.run(2.0)
    if h.v.flavour is ARDUPILOT:  # ArduPilot streams nothing unasked after a boot
        assert not h.of("GLOBAL_POSITION_INT")
    assert h.of("SYSTEM_TIME") == [] or h.of("SYSTEM_TIME")[-1].time_boot_ms < 3000


def test_gps_loss_withholds_positions_and_lands_by_the_ekf_failsafe(h):
    h.airborne_guided()
    h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000)
    h.v.lose_gps(h.t, 5.0)
    h.out.clear()
    h.run(0.9, every=lambda: h.velocity(1.0, 0.0))
    assert not h.of("GLOBAL_POSITION_INT") and h.v.mode == h.v.flavour.velocity_mode
    h.run(0.3, every=lambda: h.velocity(1.0, 0.0))
    assert h.v.mode == "LAND" and any("EKF failsafe" in m.text for m in h.of("STATUSTEXT"))
    h.run(5.0)
    assert h.of("GLOBAL_POSITION_INT")  # the estimate is back, the landing goes on
    assert h.v.mode == "LAND"


def test_forced_results_answer_in_place_of_the_vehicle(h):
    h.run(3.0)
    h.v.forced_result = lambda cmd: M.MAV_RESULT_DENIED if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM else None
    assert h.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_DENIED and not h.v.armed
    assert h.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1e5) == M.MAV_RESULT_ACCEPTED


def test_a_lost_ack_fault_carries_the_command_out_and_answers_nothing(h):
    h.run(3.0)
    h.v.ack_lost = lambda: True
    assert h.command(M.MAV_CMD_DO_SET_MODE, *h.v.flavour.mode_params("LAND")) is None and h.v.mode == "LAND"


def test_a_take_off_in_the_air_is_refused_as_arducopter_refuses_it(h):
    h.airborne_guided()
    ardupilot = h.v.flavour.name == "ardupilot"
    result = h.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0 if ardupilot else math.nan)
    assert result == (M.MAV_RESULT_FAILED if ardupilot else M.MAV_RESULT_ACCEPTED)  # "can't takeoff again"


def _gcs_heartbeat(h: Harness):
    return lambda: h.send(h.gcs.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE))


@pytest.mark.parametrize("action,mode", [("rtl", "RTL"), ("land", "LAND")])
def test_gcs_failsafe_when_the_gcs_heartbeat_stops_in_flight(h, action, mode):
    h.v.params.gcs_failsafe, h.v.params.gcs_timeout_s = action, 5.0
    h.airborne_guided()
    beat = _gcs_heartbeat(h)
    beat()
    h.run(4.9, every=lambda: h.velocity(1.0, 0.0))  # setpoints go on; the heartbeat is what counts
    assert h.v.mode == h.v.flavour.velocity_mode and not h.v.stats.failsafes
    h.run(0.3, every=lambda: h.velocity(1.0, 0.0))
    assert h.v.mode == mode and len(h.v.stats.failsafes) == 1
    assert h.v.stats.failsafes[0].startswith(f"GCS failsafe ({mode}) at ")
    assert any(m.text.startswith(f"GCS Failsafe: {mode}") for m in h.of("STATUSTEXT"))
    beat()  # the GCS comes back: the failsafe is not undone
    h.run(1.0, every=lambda: h.velocity(1.0, 0.0))
    assert h.v.mode in (mode, "LAND") and len(h.v.stats.failsafes) == 1


def test_no_gcs_failsafe_while_heartbeats_come_when_off_or_before_any_gcs(h):
    h.v.params.gcs_failsafe = "rtl"
    h.airborne_guided()  # no GCS heartbeat yet: ArduPilot's failsafe waits for a first one
    h.run(10.0, every=lambda: h.velocity(0.5, 0.0))
    beat, ticks = _gcs_heartbeat(h), iter(range(10**6))
    h.run(20.0, every=lambda: (h.velocity(0.5, 0.0), next(ticks) % 50 == 0 and beat()))  # 1 Hz
    assert h.v.mode == h.v.flavour.velocity_mode and not h.v.stats.failsafes
    h.v.params.gcs_failsafe = "off"  # as shipped: silence changes nothing
    h.run(10.0, every=lambda: h.velocity(0.5, 0.0))
    assert h.v.mode == h.v.flavour.velocity_mode and not h.v.stats.failsafes


def test_gcs_failsafe_defaults_are_the_shipped_ones(h):
    """ArduPilot ships FS_GCS_ENABLE 0; PX4's multicopter airframes set NAV_DLL_ACT 2 (Return)
    with COM_DL_LOSS_T 10 s."""
    h.airborne_guided()
    _gcs_heartbeat(h)()
    h.run(9.8, every=lambda: h.velocity(0.5, 0.0))
    assert not h.v.stats.failsafes
    h.run(0.4, every=lambda: h.velocity(0.5, 0.0))
    if h.v.flavour is ARDUPILOT:
        assert h.v.gcs_failsafe == ("off", 5.0) and not h.v.stats.failsafes
    else:
        assert h.v.gcs_failsafe == ("rtl", 10.0) and h.v.mode == "RTL"


@pytest.mark.parametrize("flavour,turns", [("ardupilot", True), ("px4", False)])
def test_with_the_heading_left_to_the_autopilot_ardupilot_turns_the_nose_along_the_track(flavour, turns):
    """As the real ones do (WP_YAW_BEHAVIOR on ArduCopter; PX4 holds): a setpoint that ignores
    yaw and yaw rate, flown east, turns an ArduPilot vehicle to face east."""
    from gasswarm.mavlink.dialect import VELOCITY_ONLY_TYPE_MASK

    h = Harness(flavour)
    h.airborne_guided()
    h.run(4.0, every=lambda: h.velocity(0.0, 2.0, mask=VELOCITY_ONLY_TYPE_MASK))
    yaw = (h.v.yaw_rad + math.pi) % (2 * math.pi) - math.pi
    assert (abs(yaw - math.pi / 2) < 0.1) if turns else abs(yaw) < 0.01


def test_the_bridge_s_setpoints_hold_the_heading_on_both(h):
    h.airborne_guided()
    h.run(4.0, every=lambda: h.velocity(0.0, 2.0))  # VELOCITY_TYPE_MASK: yaw rate 0
    assert abs((h.v.yaw_rad + math.pi) % (2 * math.pi) - math.pi) < 0.01
    assert h.v.dynamics.vel_ned_mps[1] == pytest.approx(2.0, abs=0.1)

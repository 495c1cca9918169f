"""MockVehicle: the autopilot logic of one simulated multirotor, ArduPilot or PX4 flavoured.

Transport-free: it takes decoded MAVLink messages in `handle()`, advances its dynamics in
`step()`, and writes what it sends through a MAVLink encoder the caller wires to a socket.
Times are sim seconds (the mock's speed-up clock). The behaviour it imitates is listed in
shared/PROTOCOLS.md; where the mock simplifies, the docstring of the method says so.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from gasswarm.core.rotation import yaw_matrix
from gasswarm.mavlink.flavours import ARDUPILOT, Flavour
from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.dialect import mavlink
from gasswarm.sim.vehicle_dynamics import RESPONSES, MultirotorDynamics

M = mavlink
# Messages the mock can stream, by id, and what each flavour streams unasked (PX4 does; ArduPilot
# streams nothing but HEARTBEAT until asked, see PROTOCOLS.md).
STREAMABLE = (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_ATTITUDE,
              M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
              M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE)
DEFAULT_INTERVALS_S = {
    "ardupilot": {},
    "px4": {M.MAVLINK_MSG_ID_SYS_STATUS: 1.0, M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0, M.MAVLINK_MSG_ID_ATTITUDE: 0.05,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0},
}
POSITION_MESSAGES = (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)

# type_mask bits of SET_POSITION_TARGET_LOCAL_NED
POS_IGNORED = 0b111
VEL_IGNORED = 0b111 << 3
YAW_IGNORED = 1 << 10
YAW_RATE_IGNORED = 1 << 11
TRACK_YAW_MIN_MPS = 0.5  # ArduCopter turns the nose along the track above about this speed
NED_FRAMES = (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED)
BODY_FRAMES = (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED)
SUPPORTED_FRAMES = {"ardupilot": NED_FRAMES + BODY_FRAMES, "px4": (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_NED)}


@dataclass
class MockVehicleParams:
    """Timings and limits, in sim seconds and SI units."""

    ekf_ready_s: float = 5.0  # arming is refused, and positions withheld, until then
    guid_timeout_s: float = 3.0  # ArduPilot GUID_TIMEOUT: stop without a setpoint for this long
    offboard_loss_s: float = 1.0  # PX4 COM_OF_LOSS_T: offboard signal lost -> hold
    offboard_warmup_s: float = 1.0  # PX4 >= 1.14: setpoints for this long before OFFBOARD
    offboard_min_rate_hz: float = 2.0  # PX4: the stream must run faster than this
    px4_default_takeoff_alt_m: float = 2.5  # MIS_TAKEOFF_ALT, used when param7 is NaN
    gps_failsafe_s: float = 1.0  # EKF failsafe (FS_EKF_ACTION / PX4 position loss): land after this
    # GCS failsafe (ArduPilot FS_GCS_ENABLE / FS_GCS_TIMEOUT, PX4 NAV_DLL_ACT / COM_DL_LOSS_T):
    # once a GCS was heard, its heartbeat silent for gcs_timeout_s in flight -> "rtl" or "land".
    # "default": as shipped, off on ArduPilot (FS_GCS_ENABLE 0), rtl on PX4 (its multicopter
    # airframes, SITL's 4001_gz_x500 too, set NAV_DLL_ACT 2); None: 5 s / 10 s likewise
    gcs_failsafe: str = "default"
    gcs_timeout_s: float | None = None
    land_speed_mps: float = 0.7
    rtl_speed_mps: float = 3.0
    position_gain_per_s: float = 1.0
    yaw_rate_max_dps: float = 90.0
    # how the vehicle answers a velocity setpoint (sim/vehicle_dynamics.py RESPONSES): "ideal"
    # (quick, no dead time), or "sitl": as the flavour's SITL does (fitted to it)
    response: str = "ideal"
    # the autopilot's horizontal velocity estimate less the truth, in flight (PX4 SIH: 0.2-0.4
    # m/s, slowly varying): reported as the velocity, and what velocity setpoints are flown against
    velocity_estimate_error_ne_mps: tuple[float, float] = (0.0, 0.0)


@dataclass
class Setpoint:
    vel_ned_mps: np.ndarray | None = None
    pos_ned_m: np.ndarray | None = None
    yaw_rad: float | None = None
    time_s: float = 0.0


@dataclass
class MockStats:
    setpoints: int = 0
    setpoints_ignored: int = 0
    setpoint_timeouts: int = 0
    max_setpoint_gap_s: float = 0.0  # while following setpoints in flight
    errors: int = 0
    reboots: int = 0
    failsafes: list[str] = field(default_factory=list)
    commands: dict[int, int] = field(default_factory=dict)


class MockVehicle:
    def __init__(self, sysid: int, flavour: Flavour, home: LocalFrame, send: Callable[[bytes], None],
                 params: MockVehicleParams | None = None, dynamics: MultirotorDynamics | None = None,
                 start_time_s: float = 0.0, epoch_unix_s: float | None = None) -> None:
        self.sysid = sysid
        self.flavour = flavour
        self.home = home
        self.params = params or MockVehicleParams()
        # as the flavour's SITL answers a velocity setpoint (sim/vehicle_dynamics.py)
        response = RESPONSES[flavour.name if self.params.response == "sitl" else self.params.response]
        self.dynamics = dynamics or MultirotorDynamics.responding_like(response)
        self.stats = MockStats()
        self.mav = mavlink.MAVLink(_Writer(send), srcSystem=sysid, srcComponent=M.MAV_COMP_ID_AUTOPILOT1)
        self.boot_s = start_time_s
        self.epoch_unix_s = time.time() if epoch_unix_s is None else epoch_unix_s
        self.armed = False
        self.mode = flavour.boot_mode
        self.yaw_rad = 0.0
        self.yaw_target_rad: float | None = None
        # rad/s the setpoints ask for; None with no yaw target: ArduPilot's WP_YAW_BEHAVIOR,
        # the nose along the track
        self.yaw_rate_cmd_radps: float | None = 0.0
        self.yaw_rate_radps = 0.0  # what it turns at (ATTITUDE.yawspeed)
        self.setpoint: Setpoint | None = None
        self.takeoff_alt_m: float | None = None
        self.stream_start_s: float | None = None  # PX4: start of the current unbroken setpoint stream
        self.last_setpoint_s: float | None = None
        self.guided_timed_out = False
        self.intervals_s: dict[int, float] = dict(DEFAULT_INTERVALS_S[flavour.name])
        self.next_due_s: dict[int, float] = {}
        self.next_heartbeat_s = start_time_s
        self.last_step_s = start_time_s
        self._warned: set[str] = set()
        self.first_armed_s: float | None = None  # timed faults count from here
        self.silent_until_s = -math.inf  # rebooting: deaf and mute
        self.gps_lost_from_s: float | None = None
        self.last_gcs_heartbeat_s: float | None = None  # None: no GCS heard since boot
        self.gps_lost_until_s = -math.inf
        # fault injection: a command id -> MAV_RESULT to answer instead, or None to handle it
        self.forced_result: Callable[[int], int | None] = lambda command: None

    # ------------------------------------------------------------------ inputs
    def handle(self, msg, now_s: float) -> None:
        """Process one message. A message the mock cannot handle is counted, never fatal."""
        if now_s < self.silent_until_s:
            return
        try:
            self._handle(msg, now_s)
        except Exception as e:  # noqa: BLE001 - one odd message must not take the vehicle down
            self.stats.errors += 1
            self._warn_once(f"err{msg.get_type()}", f"Mock error on {msg.get_type()}: {type(e).__name__}")

    def _handle(self, msg, now_s: float) -> None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if msg.target_system not in (0, self.sysid) or msg.target_component not in (0, M.MAV_COMP_ID_AUTOPILOT1):
                return
            if kind == "COMMAND_LONG":
                params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            else:
                params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
            self.stats.commands[msg.command] = self.stats.commands.get(msg.command, 0) + 1
            result = self.forced_result(msg.command)
            if result is None:
                result = self._command(msg.command, params, now_s)
            self.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            if msg.target_system in (0, self.sysid):
                self._setpoint(msg, now_s)
        elif kind == "HEARTBEAT" and msg.type == M.MAV_TYPE_GCS:
            self.last_gcs_heartbeat_s = now_s
        elif kind == "TIMESYNC" and msg.tc1 == 0:  # a request: answer with our time, echo theirs
            self.mav.timesync_send(int((now_s - self.boot_s) * 1e9), msg.ts1)

    def _command(self, command: int, p: tuple, now_s: float) -> int:
        if command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm(p[0] >= 0.5, force=p[1] == 21196.0, now_s=now_s)  # NaN-safe: MAVSDK sends NaN
        if command == M.MAV_CMD_DO_SET_MODE:
            mode = self.flavour.mode_from_params(p[1], p[2])
            if mode is None:
                self.statustext(M.MAV_SEVERITY_WARNING, f"Unknown mode {p[1]:g}/{p[2]:g}")
                return M.MAV_RESULT_DENIED
            return self._set_mode(mode, now_s)
        if command == M.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(p[6], now_s)
        if command == M.MAV_CMD_NAV_LAND:
            return self._set_mode("LAND", now_s)
        if command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._set_mode("RTL", now_s)
        if command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(_int(p[0]), p[1], now_s)
        if command in (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            msg_id = _int(p[0]) if command == M.MAV_CMD_REQUEST_MESSAGE else M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
            return M.MAV_RESULT_ACCEPTED if self._send_message(msg_id, now_s) else M.MAV_RESULT_UNSUPPORTED
        return M.MAV_RESULT_UNSUPPORTED

    def ekf_ready(self, now_s: float) -> bool:
        return now_s - self.boot_s >= self.params.ekf_ready_s

    def _arm(self, arm: bool, force: bool, now_s: float) -> int:
        if not arm:
            if not self.dynamics.on_ground and not force:
                self.statustext(M.MAV_SEVERITY_CRITICAL, "Disarm: vehicle is flying")
                return self.flavour.refusal_result
            self.armed = False
            return M.MAV_RESULT_ACCEPTED
        if self.armed:
            return M.MAV_RESULT_ACCEPTED
        if not self.ekf_ready(now_s) and not force:
            self.statustext(M.MAV_SEVERITY_CRITICAL, self.flavour.prearm_no_position_text)
            return self.flavour.refusal_result
        if self.mode == "OFFBOARD" and not self._offboard_stream_ok(now_s):
            self.statustext(M.MAV_SEVERITY_CRITICAL, "Arming denied: no offboard signal")
            return self.flavour.refusal_result
        self.armed = True
        if self.first_armed_s is None:
            self.first_armed_s = now_s
        return M.MAV_RESULT_ACCEPTED

    def _set_mode(self, mode: str, now_s: float) -> int:
        if mode == "OFFBOARD" and not self._offboard_stream_ok(now_s):
            self.statustext(M.MAV_SEVERITY_WARNING, "Switching to Offboard is currently not available")
            return self.flavour.refusal_result
        if mode != self.mode:  # a mode change ends a take-off and drops the old setpoint
            self.takeoff_alt_m = None
            self.setpoint = None
            self.guided_timed_out = False
        self.mode = mode
        return M.MAV_RESULT_ACCEPTED

    def _takeoff(self, param7: float, now_s: float) -> int:
        if not self.armed:
            self.statustext(M.MAV_SEVERITY_WARNING, "Takeoff: not armed")
            return self.flavour.refusal_result
        needs = self.flavour.takeoff_needs_mode
        if needs is not None and self.mode != needs:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Takeoff: switch to {needs} first")
            return M.MAV_RESULT_FAILED
        if self.flavour.takeoff_alt_amsl:  # PX4: param7 is AMSL; NaN means MIS_TAKEOFF_ALT above home
            alt = self.params.px4_default_takeoff_alt_m if math.isnan(param7) else param7 - self.home.alt_amsl_m
        else:  # ArduPilot: above home
            alt = param7
        if not alt > 0:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Takeoff: bad altitude {alt:.1f} m")
            return M.MAV_RESULT_DENIED
        self.takeoff_alt_m = float(alt)
        self.setpoint = None
        if self.flavour.takeoff_mode is not None:
            self.mode = self.flavour.takeoff_mode
        return M.MAV_RESULT_ACCEPTED

    def _set_interval(self, msg_id: int, interval_us: float, now_s: float) -> int:
        if msg_id not in STREAMABLE:
            return M.MAV_RESULT_UNSUPPORTED if msg_id != M.MAVLINK_MSG_ID_HEARTBEAT else M.MAV_RESULT_ACCEPTED
        if interval_us < 0:
            self.intervals_s.pop(msg_id, None)
        elif interval_us == 0:
            default = DEFAULT_INTERVALS_S[self.flavour.name].get(msg_id)
            if default is None:
                self.intervals_s.pop(msg_id, None)
            else:
                self.intervals_s[msg_id] = default
        else:
            self.intervals_s[msg_id] = interval_us * 1e-6
        self.next_due_s[msg_id] = now_s
        return M.MAV_RESULT_ACCEPTED

    def _offboard_stream_ok(self, now_s: float) -> bool:
        p = self.params
        return (self.stream_start_s is not None and self.last_setpoint_s is not None
                and now_s - self.last_setpoint_s <= 1.0 / p.offboard_min_rate_hz
                and now_s - self.stream_start_s >= p.offboard_warmup_s)

    def _setpoint(self, msg, now_s: float) -> None:
        """Velocity and/or position setpoints, honouring type_mask and coordinate_frame.

        Acceleration and yaw-rate fields are not simulated; a setpoint that only carries them is
        ignored and counted.
        """
        if msg.coordinate_frame not in SUPPORTED_FRAMES[self.flavour.name]:
            self.stats.setpoints_ignored += 1
            self._warn_once(f"frame{msg.coordinate_frame}", f"Setpoint frame {msg.coordinate_frame} not supported")
            return
        mask = msg.type_mask
        use_pos = (mask & POS_IGNORED) != POS_IGNORED
        use_vel = (mask & VEL_IGNORED) != VEL_IGNORED
        if not (use_pos or use_vel):
            self.stats.setpoints_ignored += 1
            self._warn_once("mask", f"Setpoint type_mask {mask:#x} has no position or velocity")
            return
        # PX4 counts any setpoint as offboard proof of life; a gap longer than 1/min_rate restarts it.
        if self.last_setpoint_s is None or now_s - self.last_setpoint_s > 1.0 / self.params.offboard_min_rate_hz:
            self.stream_start_s = now_s
        self.last_setpoint_s = now_s
        if self.mode != self.flavour.velocity_mode:
            self.stats.setpoints_ignored += 1  # ArduPilot follows them only in GUIDED, PX4 in OFFBOARD
            return
        if self.setpoint is not None and self.armed and not self.dynamics.on_ground:
            self.stats.max_setpoint_gap_s = max(self.stats.max_setpoint_gap_s, now_s - self.setpoint.time_s)
        self.takeoff_alt_m = None  # a setpoint ends a GUIDED take-off
        body = msg.coordinate_frame in BODY_FRAMES
        rot = _yaw_matrix(self.yaw_rad) if body else np.eye(3)
        sp = Setpoint(time_s=now_s)
        if use_vel:
            sp.vel_ned_mps = rot @ np.array([msg.vx, msg.vy, msg.vz], dtype=float)
        if use_pos:
            p = np.array([msg.x, msg.y, msg.z], dtype=float)
            offset = msg.coordinate_frame in (M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_OFFSET_NED)
            sp.pos_ned_m = self.dynamics.pos_ned_m + rot @ p if offset else p
        if not mask & YAW_IGNORED:
            sp.yaw_rad = float(msg.yaw)
            self.yaw_target_rad, self.yaw_rate_cmd_radps = sp.yaw_rad, None
        elif not mask & YAW_RATE_IGNORED:
            self.yaw_target_rad, self.yaw_rate_cmd_radps = None, float(msg.yaw_rate)
        else:  # heading left to the autopilot: ArduCopter faces along the track, PX4 holds it
            self.yaw_target_rad = None
            self.yaw_rate_cmd_radps = None if self.flavour.faces_along_track else 0.0
        self.setpoint = sp
        self.guided_timed_out = False
        self.stats.setpoints += 1

    # ------------------------------------------------------------------ faults
    def reboot(self, now_s: float, silent_s: float) -> None:
        """Restart the autopilot: motors stop (a multirotor falls), streams and mode are
        forgotten, and nothing is sent or heard until it has booted `silent_s` later."""
        self.stats.reboots += 1
        self.stats.failsafes.append(f"reboot at {now_s:.1f} s")
        self.armed = False
        self.dynamics.pos_ned_m[2] = 0.0
        self.dynamics.vel_ned_mps[:] = 0.0
        self.mode = self.flavour.boot_mode
        self.setpoint = self.takeoff_alt_m = self.yaw_target_rad = None
        self.stream_start_s = self.last_setpoint_s = self.last_gcs_heartbeat_s = None
        self.intervals_s = dict(DEFAULT_INTERVALS_S[self.flavour.name])
        self.next_due_s = {}
        self.silent_until_s = now_s + silent_s
        self.boot_s = self.silent_until_s
        self.next_heartbeat_s = self.silent_until_s

    def lose_gps(self, now_s: float, for_s: float) -> None:
        self.gps_lost_from_s, self.gps_lost_until_s = now_s, now_s + for_s

    def gps_ok(self, now_s: float) -> bool:
        return not (self.gps_lost_from_s is not None and now_s < self.gps_lost_until_s)

    def _gps_failsafe(self, now_s: float) -> None:
        """Both autopilots land when the position estimate is lost in a position-controlled mode."""
        if (not self.gps_ok(now_s) and now_s - self.gps_lost_from_s >= self.params.gps_failsafe_s
                and self.armed and self.mode not in ("LAND", "STABILIZE")):
            self.mode, self.setpoint, self.takeoff_alt_m = "LAND", None, None
            self.stats.failsafes.append(f"EKF failsafe at {now_s:.1f} s")
            self.statustext(M.MAV_SEVERITY_CRITICAL, "EKF failsafe: position lost, landing")

    @property
    def gcs_failsafe(self) -> tuple[str, float]:
        """(action, timeout_s) of the GCS failsafe, the flavour's defaults filled in."""
        p, f = self.params, self.flavour
        action = f.gcs_failsafe_default if p.gcs_failsafe == "default" else p.gcs_failsafe
        return action, p.gcs_timeout_s if p.gcs_timeout_s is not None else f.gcs_timeout_default_s

    def _gcs_failsafe(self, now_s: float) -> None:
        """The GCS (the bridge) went silent in flight: RTL or land, if the failsafe is on. Not
        undone when the GCS comes back: the pilot (or the bridge) must take it back."""
        action, timeout_s = self.gcs_failsafe
        last = self.last_gcs_heartbeat_s
        if (action == "off" or last is None or now_s - last <= timeout_s or not self.armed
                or self.dynamics.on_ground or self.mode in ("LAND", "RTL")):
            return
        self.mode, self.setpoint, self.takeoff_alt_m = ("RTL" if action == "rtl" else "LAND"), None, None
        self.last_gcs_heartbeat_s = None  # one failsafe per silence
        self.stats.failsafes.append(f"GCS failsafe ({self.mode}) at {now_s:.1f} s")
        self.statustext(M.MAV_SEVERITY_CRITICAL, f"GCS Failsafe: {self.mode}")

    # ------------------------------------------------------------------ time
    def step(self, now_s: float) -> None:
        """Advance the vehicle to `now_s` in sub-steps of at most 20 ms sim time."""
        while self.last_step_s < now_s:
            dt = min(0.02, now_s - self.last_step_s)
            self._physics(dt, self.last_step_s + dt)
            self.last_step_s += dt
        if now_s < self.silent_until_s:
            return
        self._gps_failsafe(now_s)
        self._gcs_failsafe(now_s)
        self._emit_due(now_s)

    def _physics(self, dt: float, now_s: float) -> None:
        cmd = self._velocity_command(now_s)
        self.dynamics.step(cmd, dt)
        max_step = math.radians(self.params.yaw_rate_max_dps) * dt
        yaw_before = self.yaw_rad
        target = self.yaw_target_rad
        v = self.dynamics.vel_ned_mps
        following = self.setpoint is not None and self.mode == self.flavour.velocity_mode
        if target is None and following and self.yaw_rate_cmd_radps is None and math.hypot(v[0], v[1]) > TRACK_YAW_MIN_MPS:
            target = math.atan2(v[1], v[0])  # ArduCopter: the nose along the track
        if target is not None:
            err = (target - self.yaw_rad + math.pi) % (2 * math.pi) - math.pi
            self.yaw_rad = (self.yaw_rad + max(-max_step, min(max_step, err))) % (2 * math.pi)
        elif following and self.yaw_rate_cmd_radps:
            step = max(-max_step, min(max_step, self.yaw_rate_cmd_radps * dt))
            self.yaw_rad = (self.yaw_rad + step) % (2 * math.pi)
        self.yaw_rate_radps = ((self.yaw_rad - yaw_before + math.pi) % (2 * math.pi) - math.pi) / dt
        if self.armed and self.mode == "LAND" and self.dynamics.on_ground:
            self.armed = False  # both autopilots disarm on touchdown
            self.statustext(M.MAV_SEVERITY_INFO, "Landed, disarmed")

    def _velocity_command(self, now_s: float) -> np.ndarray:
        p, dyn = self.params, self.dynamics
        zero = np.zeros(3)
        last_sp = -math.inf if self.last_setpoint_s is None else self.last_setpoint_s
        if self.mode == "OFFBOARD" and now_s - last_sp > p.offboard_loss_s:
            self.stats.setpoint_timeouts += 1  # PX4 COM_OBL_RC_ACT: hold
            self.mode, self.setpoint = "HOLD", None
            self.statustext(M.MAV_SEVERITY_CRITICAL, "Failsafe: offboard signal lost, holding")
        if not self.armed:
            return zero
        if self.mode == "LAND":
            return np.array([0.0, 0.0, p.land_speed_mps])
        if self.mode == "RTL":
            to_home = -dyn.pos_ned_m[:2]
            dist = float(np.linalg.norm(to_home))
            if dist < 0.5:
                self.mode = "LAND"
                return zero
            v = to_home / dist * min(p.rtl_speed_mps, dist * p.position_gain_per_s)
            return np.array([v[0], v[1], 0.0])
        if self.takeoff_alt_m is not None and self.mode in ("GUIDED", "TAKEOFF"):
            err = self.takeoff_alt_m - (-dyn.pos_ned_m[2])
            if err <= 0.1:
                self.takeoff_alt_m = None
                if self.flavour.takeoff_done_mode is not None:
                    self.mode = self.flavour.takeoff_done_mode
                return zero
            return np.array([0.0, 0.0, -max(0.3, min(2.0, err))])
        if self.mode == self.flavour.velocity_mode and self.setpoint is not None:
            if self.flavour is ARDUPILOT and now_s - self.setpoint.time_s > p.guid_timeout_s:
                if not self.guided_timed_out:  # GUID_TIMEOUT: stop and hold
                    self.guided_timed_out = True
                    self.stats.setpoint_timeouts += 1
                return zero
            v = self._track(self.setpoint)
            v[:2] -= self.params.velocity_estimate_error_ne_mps  # its estimate follows the setpoint
            return v
        return zero

    def _estimated_velocity(self) -> np.ndarray:
        v = self.dynamics.vel_ned_mps.copy()
        if self.armed and not self.dynamics.on_ground:
            v[:2] += self.params.velocity_estimate_error_ne_mps
        return v

    def _track(self, sp: Setpoint) -> np.ndarray:
        v = np.zeros(3) if sp.vel_ned_mps is None else sp.vel_ned_mps.copy()
        if sp.pos_ned_m is not None:
            v += self.params.position_gain_per_s * (sp.pos_ned_m - self.dynamics.pos_ned_m)
        return v

    # ------------------------------------------------------------------ outputs
    def _emit_due(self, now_s: float) -> None:
        if now_s >= self.next_heartbeat_s:
            self._send_message(M.MAVLINK_MSG_ID_HEARTBEAT, now_s)
            self.next_heartbeat_s = max(self.next_heartbeat_s + 1.0, now_s)
        for msg_id, interval in list(self.intervals_s.items()):
            due = self.next_due_s.get(msg_id, now_s)
            if now_s >= due:
                self._send_message(msg_id, now_s)
                self.next_due_s[msg_id] = max(due + interval, now_s)

    def _send_message(self, msg_id: int, now_s: float) -> bool:
        """Send one message now; False if the mock cannot produce it (or not yet)."""
        if msg_id in POSITION_MESSAGES and not (self.ekf_ready(now_s) and self.gps_ok(now_s)):
            return True  # withheld until the EKF has a position, like ArduPilot
        boot_ms = int((now_s - self.boot_s) * 1000) & 0xFFFFFFFF
        dyn, mav = self.dynamics, self.mav
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
            base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED
            if self.armed:
                base |= M.MAV_MODE_FLAG_SAFETY_ARMED
            status = M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY
            mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, self.flavour.autopilot, base,
                               self.flavour.modes[self.mode], status)
        elif msg_id == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon, alt = self.home.to_geodetic(*dyn.pos_ned_m)
            v = self._estimated_velocity() * 100
            hdg = int(math.degrees(self.yaw_rad) * 100) % 36000
            mav.global_position_int_send(boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                         int(round(alt * 1000)), int(round(-dyn.pos_ned_m[2] * 1000)),
                                         int(v[0]), int(v[1]), int(v[2]), hdg)
        elif msg_id == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            x, y, z = dyn.pos_ned_m
            vx, vy, vz = self._estimated_velocity()
            mav.local_position_ned_send(boot_ms, x, y, z, vx, vy, vz)
        elif msg_id == M.MAVLINK_MSG_ID_ATTITUDE:
            yaw = (self.yaw_rad + math.pi) % (2 * math.pi) - math.pi
            mav.attitude_send(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, self.yaw_rate_radps)
        elif msg_id == M.MAVLINK_MSG_ID_SYS_STATUS:
            sensors = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_GPS)
            health = sensors if self.ekf_ready(now_s) else sensors & ~M.MAV_SYS_STATUS_SENSOR_GPS
            mav.sys_status_send(sensors, sensors, health, 200, 16800, -1, -1, 0, 0, 0, 0, 0, 0)
        elif msg_id == M.MAVLINK_MSG_ID_SYSTEM_TIME:
            mav.system_time_send(int((self.epoch_unix_s + now_s) * 1e6), boot_ms)
        elif msg_id == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            landed = M.MAV_LANDED_STATE_ON_GROUND if dyn.on_ground else M.MAV_LANDED_STATE_IN_AIR
            mav.extended_sys_state_send(M.MAV_VTOL_STATE_UNDEFINED, landed)
        elif msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            caps = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
            mav.autopilot_version_send(caps, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.sysid)
        else:
            return False
        return True

    def statustext(self, severity: int, text: str) -> None:
        self.mav.statustext_send(severity, text.encode()[:50])

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.statustext(M.MAV_SEVERITY_WARNING, text)


class _Writer:
    """File-like sink for pymavlink's encoder."""

    def __init__(self, send: Callable[[bytes], None]) -> None:
        self._send = send

    def write(self, buf: bytes) -> None:
        self._send(bytes(buf))


def _int(x: float, default: int = -1) -> int:
    """A float command parameter as an int; NaN or inf (unused params) become `default`."""
    return int(x) if math.isfinite(x) else default


def _yaw_matrix(yaw_rad: float) -> np.ndarray:
    """The body-to-NED rotation in 3-D: yaw in the horizontal, down unchanged."""
    m = np.eye(3)
    m[:2, :2] = yaw_matrix(yaw_rad)
    return m

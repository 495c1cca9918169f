"""MockCommands: what the mock vehicle does with what it hears: COMMAND_LONG/COMMAND_INT (modes, arming,
take-off, message intervals), each answered by a COMMAND_ACK, and SET_POSITION_TARGET_LOCAL_NED
honouring its type_mask and frame.

A part of MockVehicle (autopilots/mock/vehicle.py), whose __init__ holds the state every part
shares."""

from __future__ import annotations

import math

import numpy as np

from gasswarm.autopilots.mock.types import (BODY_FRAMES, DEFAULT_INTERVALS_S, POS_IGNORED, STREAMABLE,
                                     SUPPORTED_FRAMES, VEL_IGNORED, YAW_IGNORED, YAW_RATE_IGNORED, Setpoint, _int,
                                     _yaw_matrix)
from gasswarm.mavlink.dialect import M


class MockCommands:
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
            if self.ack_lost():
                return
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
        # home set again where the EKF's altitude now says the ground is (it arms on the ground)
        self.home_alt_reported_m = self.home.alt_amsl_m + self.params.ekf_alt_offset_m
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
        if self.flavour.name == "ardupilot" and not self.dynamics.on_ground:
            return M.MAV_RESULT_FAILED  # ArduCopter's do_user_takeoff: "can't takeoff again" once in the air
        if self.flavour.takeoff_alt_amsl:  # PX4: param7 is AMSL; NaN means MIS_TAKEOFF_ALT above home
            alt = (self.params.px4_default_takeoff_alt_m if math.isnan(param7)
                   else param7 - self.params.ekf_alt_offset_m - self.home.alt_amsl_m)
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

"""MockTelemetry: what the mock vehicle sends: HEARTBEAT and the streams at the intervals asked for (or the
flavour's defaults), STATUSTEXT.

A part of MockVehicle (autopilots/mock/vehicle.py), whose __init__ holds the state every part
shares."""

from __future__ import annotations

import math

from gasswarm.autopilots.mock.types import POSITION_MESSAGES
from gasswarm.mavlink.dialect import M


class MockTelemetry:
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
            alt += self.params.ekf_alt_offset_m  # as its EKF estimates it
            v = self._estimated_velocity() * 100
            hdg = int(math.degrees(self.yaw_rad) * 100) % 36000
            mav.global_position_int_send(boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                         int(round(alt * 1000)), int(round((alt - self.home_alt_reported_m) * 1000)),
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

"""MockMotion: how the mock vehicle moves: each step, the mode's velocity (land, RTL, take-off, the
setpoint, the setpoint timeouts) through the vehicle dynamics.

A part of MockVehicle (autopilots/mock/vehicle.py), whose __init__ holds the state every part
shares."""

from __future__ import annotations

import math

import numpy as np

from gasswarm.mavlink.flavours import ARDUPILOT
from gasswarm.autopilots.mock.types import TRACK_YAW_MIN_MPS, Setpoint
from gasswarm.mavlink.dialect import M


PHYSICS_STEP_S = 0.02  # sim s: the dynamics' step (a mock's fleet steps on this grid)


class MockMotion:
    def step(self, now_s: float) -> None:
        """Advance the vehicle alone to `now_s` in sub-steps of at most PHYSICS_STEP_S, then
        send what is due. (A MockAutopilot steps its vehicles together: mock/fleet.py.)"""
        while self.last_step_s < now_s:
            dt = min(PHYSICS_STEP_S, now_s - self.last_step_s)
            self.dynamics.step(self.velocity_command(self.last_step_s + dt), dt)
            self.after_move(dt, self.last_step_s + dt)
            self.last_step_s += dt
        self.emit(now_s)

    def emit(self, now_s: float) -> None:
        """The failsafes' checks, then every message due by `now_s`; nothing while rebooting."""
        if now_s < self.silent_until_s:
            return
        self._gps_failsafe(now_s)
        self._gcs_failsafe(now_s)
        self._emit_due(now_s)

    def after_move(self, dt: float, now_s: float) -> None:
        """After the dynamics moved it dt to `now_s`: the nose turned, a landing disarmed."""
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

    def velocity_command(self, now_s: float) -> np.ndarray:
        """What the mode flies at `now_s` (NED, m/s): the dynamics' command."""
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

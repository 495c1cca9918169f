"""MockFailsafes: the mock vehicle's faults and failsafes: a reboot, GPS loss and the EKF failsafe, the GCS
(datalink-loss) failsafe.

A part of MockVehicle (autopilots/mock/vehicle.py), whose __init__ holds the state every part
shares."""

from __future__ import annotations

from gasswarm.autopilots.mock.types import DEFAULT_INTERVALS_S, M


class MockFailsafes:
    def reboot(self, now_s: float, silent_s: float) -> None:
        """Restart the autopilot: motors stop (a multirotor falls), streams and mode are
        forgotten, and nothing is sent or heard until it has booted `silent_s` later."""
        self.stats.reboots += 1
        self.stats.failsafes.append(f"reboot at {now_s:.1f} s")
        self.armed = False
        self.dynamics.pos_ned_m[2] = 0.0
        self.dynamics.vel_ned_mps[:] = 0.0
        self.mode = self.flavour.boot_mode
        self.home_alt_reported_m = self.home.alt_amsl_m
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

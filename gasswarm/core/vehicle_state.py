"""VehicleState: the latest telemetry of one vehicle, in the swarm's shared local frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class VehicleState:
    """A snapshot of one vehicle.

    pos_ned_m / vel_ned_mps: position and velocity in the swarm's shared NED frame (metres,
    m/s), from GLOBAL_POSITION_INT and the configured geodetic origin. alt_rel_m: height above
    the vehicle's home (m, up). yaw_rad: heading, 0 = north, positive clockwise seen from above.
    time_s: bridge clock time when the position was received (vehicle seconds).
    boot_time_s: the autopilot's own time since boot (SYSTEM_TIME / time_boot_ms).
    yaw_time_s: bridge clock time the yaw was received (ATTITUDE), None: with the position (a
    simulated state); yaw_rad is NaN while no heading has been received. yaw_rate_radps: its
    rate, for extrapolation.
    """

    time_s: float
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    alt_rel_m: float
    yaw_rad: float
    armed: bool
    mode: str
    boot_time_s: float = 0.0
    has_position: bool = True
    yaw_time_s: float | None = None
    yaw_rate_radps: float = 0.0
    on_ground: bool | None = None

    @property
    def pos_ne_m(self) -> np.ndarray:
        return np.asarray(self.pos_ned_m[:2], dtype=float)

    def yaw_age_s(self, now_s: float) -> float:
        """Vehicle seconds since the heading was measured (inf: never)."""
        if not math.isfinite(self.yaw_rad):
            return math.inf
        return now_s - (self.time_s if self.yaw_time_s is None else self.yaw_time_s)

    @property
    def landed(self) -> bool:
        """Disarmed on the ground: by the autopilot's land detector where it reports one, else
        by the height above home."""
        return not self.armed and (self.alt_rel_m < 0.3 if self.on_ground is None else self.on_ground)

    @property
    def speed_h_mps(self) -> float:
        return float(np.hypot(self.vel_ned_mps[0], self.vel_ned_mps[1]))

    def extrapolated(self, now_s: float, latency_s: float = 0.0, max_s: float = 1.0) -> "VehicleState":
        """Where the vehicle is at `now_s`: the report is `latency_s` old when it arrives and
        `now_s - time_s` older since; dead-reckoned with its own velocity, at most `max_s` ahead
        (beyond that a stale report is better left stale)."""
        dt = min(max(now_s - self.time_s + latency_s, 0.0), max_s)
        yaw_t = self.time_s if self.yaw_time_s is None else self.yaw_time_s
        dt_yaw = min(max(now_s - yaw_t + latency_s, 0.0), max_s)
        yaw = (self.yaw_rad + self.yaw_rate_radps * dt_yaw + math.pi) % (2 * math.pi) - math.pi
        # the constructor, not dataclasses.replace: this runs per vehicle per tick, and replace
        # costs three times as much
        return VehicleState(self.time_s, self.pos_ned_m + self.vel_ned_mps * dt, self.vel_ned_mps,
                            self.alt_rel_m - float(self.vel_ned_mps[2]) * dt, yaw, self.armed,
                            self.mode, self.boot_time_s, self.has_position, self.yaw_time_s, self.yaw_rate_radps,
                            self.on_ground)

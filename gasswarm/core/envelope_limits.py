"""EnvelopeLimits: every limit the safety envelope enforces on a velocity command, with the one
default of each (the config's SafetyConfig takes them from here)."""

from __future__ import annotations

from dataclasses import dataclass

from gasswarm.core.geofence import Geofence

DEFAULT_MAX_ACCEL_MPS2 = 5.0


@dataclass(frozen=True)
class EnvelopeLimits:
    max_speed_mps: float = 5.0
    max_climb_mps: float = 1.5
    max_accel_mps2: float = DEFAULT_MAX_ACCEL_MPS2
    min_separation_m: float | None = None
    separation_gain_per_s: float = 0.5
    # neighbours further than this are not looked at; None: separation_range_for() these limits
    separation_range_m: float | None = None
    separation_buffer_m: float = 1.0  # the layer keeps min_separation_m + this
    # the deceleration the vehicle really has (m/s^2), for its braking distance towards another
    # vehicle and the fence; None: max_accel_mps2. PX4 SIH brakes at about 1.5 m/s^2 whatever its
    # setpoints ask
    braking_decel_mps2: float | None = None
    # s from a command to the vehicle braking on it (dead time + velocity time constant): the
    # stopping distance is v T + v^2 / 2a. PX4 SIH: 1.4 s; at 0 it overshot a fence by 0.01 m
    response_time_s: float = 0.0
    fence: Geofence | None = None
    fence_gain_per_s: float = 0.5
    fence_standoff_m: float = 1.0  # the vehicle stops this far inside the fence
    alt_min_m: float | None = None
    alt_max_m: float | None = None
    alt_gain_per_s: float = 0.5

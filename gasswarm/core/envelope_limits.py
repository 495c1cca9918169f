"""EnvelopeLimits: every limit the safety envelope enforces on a velocity command, with the one
default of each (the config's SafetyConfig takes them from here), and the laws that turn a limit
into a speed: the stopping speed and the separation layer's closing speed (shared by the
bridge's envelope and the simulator's robots)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gasswarm.core.geofence import Geofence
from gasswarm.core.walls import Walls

DEFAULT_MAX_ACCEL_MPS2 = 5.0
RETURN_SPEED_MPS = 1.0  # back inside the fence / band, or apart, at this speed once outside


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
    # the site map's walls (core/walls.py): no vehicle within wall_clearance_m of one (its size and
    # its position's error); the fence's law aims fence_standoff_m further off, sliding along it
    walls: Walls | None = None
    wall_clearance_m: float = 1.0
    alt_min_m: float | None = None
    alt_max_m: float | None = None
    alt_gain_per_s: float = 0.5


def braking_decel(limits: EnvelopeLimits) -> float:
    return limits.braking_decel_mps2 if limits.braking_decel_mps2 is not None else limits.max_accel_mps2


def stopping_speed(limits: EnvelopeLimits, room_m):
    """The speed from which the vehicle still stops within room_m (array or float, >= 0): the
    root of v T + v^2 / 2a = room, sqrt(2 a room) when T = 0."""
    a, t = braking_decel(limits), limits.response_time_s
    return a * (np.sqrt(t * t + 2.0 * np.asarray(room_m) / a) - t)


def stopping_distance_m(limits: EnvelopeLimits, speed_mps: float) -> float:
    """How far the vehicle goes from speed_mps before it stands: v T + v^2 / 2a."""
    return speed_mps * limits.response_time_s + speed_mps ** 2 / (2.0 * braking_decel(limits))


def separation_caps(limits: EnvelopeLimits, gap_m) -> np.ndarray:
    """The speed a vehicle may close on a neighbour at a gap (m beyond the separation it keeps;
    array), its half of the pair's: min(separation_gain_per_s * gap, stopping_speed(gap)) / 2.
    Negative: inside the gap, move apart (at most RETURN_SPEED_MPS)."""
    gap = np.asarray(gap_m, dtype=float)
    room = np.maximum(gap, 0.0)
    closing = 0.5 * np.minimum(limits.separation_gain_per_s * room, stopping_speed(limits, room))
    apart = -np.minimum(0.5 * np.maximum(RETURN_SPEED_MPS, limits.separation_gain_per_s * -gap), RETURN_SPEED_MPS)
    return np.where(gap >= 0, closing, apart)

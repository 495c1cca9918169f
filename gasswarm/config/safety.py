"""The safety envelope every setpoint passes (bridge/safety_envelope.py) and the safe state."""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field, model_validator

from gasswarm.config.base import NEPoint, PositiveFloat, Strict
from gasswarm.core.envelope_limits import DEFAULT_MAX_ACCEL_MPS2, EnvelopeLimits
from gasswarm.core.geofence import CircleFence, Geofence, PolygonFence
from gasswarm.core.walls import Walls


class CircleFenceConfig(Strict):
    kind: Literal["circle"]
    centre_ne_m: NEPoint = (0.0, 0.0)
    radius_m: PositiveFloat

    def build(self) -> Geofence:
        return CircleFence(tuple(self.centre_ne_m), self.radius_m)


class PolygonFenceConfig(Strict):
    kind: Literal["polygon"]
    vertices_ne_m: list[NEPoint] = Field(min_length=3)

    @model_validator(mode="after")
    def _a_simple_polygon(self) -> "PolygonFenceConfig":
        self.build()  # ValueError: collinear, crossing itself, not finite
        return self

    def build(self) -> Geofence:
        return PolygonFence(tuple(tuple(v) for v in self.vertices_ne_m))


class SafetyConfig(Strict):
    """The envelope every setpoint passes (bridge/safety_envelope.py) and the safe state."""

    max_speed_mps: PositiveFloat = 5.0
    max_climb_mps: PositiveFloat = 1.5
    max_accel_mps2: PositiveFloat = DEFAULT_MAX_ACCEL_MPS2
    min_separation_m: PositiveFloat | None = None  # None: no separation layer
    separation_gain_per_s: PositiveFloat = 0.5
    separation_buffer_m: float = Field(1.0, ge=0)  # kept on top of min_separation_m (telemetry lags)
    # the vehicle's real deceleration, for its stopping distance to another and to the fence
    # (default max_accel_mps2)
    braking_decel_mps2: PositiveFloat | None = None
    # s from a command to the vehicle braking on it (dead time + velocity time constant), for the
    # same stopping distances: v T + v^2 / 2a
    response_time_s: float = Field(0.0, ge=0, le=10)
    geofence: Annotated[Union[CircleFenceConfig, PolygonFenceConfig], Field(discriminator="kind")] | None = None
    fence_gain_per_s: PositiveFloat = 0.5
    # no vehicle comes within this of a wall of the site map (site.walls_ne_m): its size and its
    # position's error; the envelope aims 1 m further off (as it stops 1 m inside the fence)
    wall_clearance_m: PositiveFloat = 1.0
    alt_min_m: float | None = Field(None, ge=0)
    alt_max_m: float | None = Field(None, gt=0)
    # what every vehicle still flying is told on an abort (Ctrl-C, SIGTERM, internal error)
    safe_action: Literal["land", "rtl"] = "land"

    @model_validator(mode="after")
    def _band(self) -> "SafetyConfig":
        if self.alt_min_m is not None and self.alt_max_m is not None and self.alt_min_m >= self.alt_max_m:
            raise ValueError(f"alt_min_m ({self.alt_min_m:g}) must be below alt_max_m ({self.alt_max_m:g})")
        return self

    def build(self, walls: Walls | None = None) -> EnvelopeLimits:
        """`walls`: the site map's (config/site.py)."""
        return EnvelopeLimits(self.max_speed_mps, self.max_climb_mps, self.max_accel_mps2, self.min_separation_m,
                              self.separation_gain_per_s, separation_buffer_m=self.separation_buffer_m,
                              braking_decel_mps2=self.braking_decel_mps2,
                              response_time_s=self.response_time_s,
                              fence=self.geofence.build() if self.geofence else None,
                              fence_gain_per_s=self.fence_gain_per_s, alt_min_m=self.alt_min_m,
                              alt_max_m=self.alt_max_m, walls=walls, wall_clearance_m=self.wall_clearance_m)

"""How the bridge flies each vehicle: rates, altitude, supervision timeouts, what happens at the source."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from gasswarm.config.base import PositiveFloat, Strict




class FlightConfig(Strict):
    altitude_m: float = Field(5.0, ge=1, le=120)
    control_rate_hz: float = Field(10.0, ge=1, le=50)
    setpoint_rate_hz: float = Field(10.0, ge=10, le=50)  # margin over ArduPilot (>= 5 Hz) and PX4 (> 2 Hz)
    max_flight_time_s: PositiveFloat = 300.0
    # timer: decide at control_rate_hz; sensor: decide on every complete sensor frame (CAN
    # arrays), and at least at control_rate_hz
    control_trigger: Literal["timer", "sensor"] = "timer"
    altitude_gain_per_s: PositiveFloat = 1.0
    max_climb_mps: PositiveFloat = 1.0
    # link supervision: no position for telemetry_timeout_s -> hold and mark the link lost; lost
    # for longer than link_lost_abort_s -> give the vehicle up to its own failsafe
    telemetry_timeout_s: PositiveFloat = 1.0
    link_lost_abort_s: PositiveFloat = 30.0
    # PX4 drops to HOLD when offboard setpoints stop; re-enter OFFBOARD when the link is back
    resume_after_failsafe: bool = True
    # the control loop (every vehicle's decisions) silent this long -> a controller hangs: every
    # vehicle still seeking takes the safe action. Meanwhile the links stream zero velocity.
    control_stall_s: PositiveFloat = 10.0
    # what a vehicle does once it has found the source: land where it stands (the separation
    # layer keeps it clear of every other vehicle, landed ones too), hover there until every
    # vehicle's seek has ended and then land, or return to launch: flown home by the bridge
    # through the safety envelope (the autopilot's RTL knows nothing of the others), landed there
    on_source: Literal["land", "hover", "rtl"] = "land"
    return_speed_mps: PositiveFloat = 2.0  # on_source rtl: the bridge flies it home at this speed
    # s: measure how far the autopilot's velocity estimate is off its own position track and take
    # it out of every setpoint, low-passed over this long (PX4 SIH: 0.29 m/s rms, set 1.0 in
    # sitl_px4.yaml); None: off, the default: on a real GPS a position glitch becomes setpoint error
    velocity_bias_tau_s: PositiveFloat | None = None
    # with peers (one bridge per drone): vehicle seconds to hear every one of them before arming;
    # a peer not heard by then is a refusal to take off (no separation from what it cannot hear)
    peer_wait_s: PositiveFloat = 60.0

"""LinkSupervisor: each tick, before a vehicle's controller runs, is its link sound and is the
vehicle still ours? Without fresh telemetry it is held and marked lost while the rest fly on
(and its streams asked for again: a rebooted autopilot forgets them); when telemetry returns its
state is read again before setpoints resume; a disarm, a failsafe mode or a mode a pilot chose
hands it over; PX4's offboard-loss HOLD after an outage is taken back. Without a fresh heading
it holds too."""

from __future__ import annotations

import asyncio
import math
from typing import Callable

import numpy as np

from gasswarm.bridge.link.vehicle_link import TakenOver
from gasswarm.bridge.vehicle_run import VehicleRun
from gasswarm.config.flight import FlightConfig
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.mavlink.flavours import PX4, down_modes

HEARTBEAT_LOST_S = 5.0  # heartbeats come at 1 Hz (ArduPilot's FS_GCS_TIMEOUT is 5 s too)
STREAMS_AGAIN_S = 3.0  # heartbeat without positions this long: ask for the streams again
# s: a PX4 HOLD this soon after an outage the bridge recorded (link lost, setpoint stream
# silent) is its offboard-loss failsafe, and OFFBOARD is entered again; any other HOLD (a pilot,
# a GCS, PX4's own geofence) is a hand-over
OUTAGE_RESUME_WINDOW_S = 10.0


class LinkSupervisor:
    def __init__(self, flight: FlightConfig, log: Callable[[str], None]) -> None:
        self.flight, self.log = flight, log

    async def supervise(self, r: VehicleRun, state: VehicleState, now: float) -> bool | str:
        """Link supervision for one tick: True, fly on; False, don't run the controller this tick
        (the link is lost, or being taken back); an outcome (str), the vehicle is no longer ours
        and its controlled flight ends so (disarmed, autopilot_failsafe, mode_changed, link_lost)."""
        f = self.flight
        link = r.link
        heartbeat_ok = link.seconds_since_heartbeat <= HEARTBEAT_LOST_S
        heartbeat_recent = link.seconds_since_heartbeat <= 2.0  # not one beat missed
        if heartbeat_ok and not link.armed:  # the heartbeat tells even when positions stopped
            self.log(f"{r.name}: disarmed in flight (autopilot rebooted, or landed by a failsafe)")
            return "disarmed"
        if heartbeat_ok and link.mode in down_modes(link.flavour):
            self.log(f"{r.name}: the autopilot switched to {link.mode}: giving it control")
            return "autopilot_failsafe"
        if link.seconds_since_position > f.telemetry_timeout_s or not heartbeat_ok:
            if r.link_lost_since_s is None:
                r.link_lost_since_s = now
                r.link_losses += 1
                what = ("NO POSITION (heartbeat still coming)" if heartbeat_ok else
                        f"LINK LOST (no heartbeat for {link.seconds_since_heartbeat:.1f} s)")
                self.log(f"{r.name}: {what}, no position for {link.seconds_since_position:.1f} s: holding; "
                         "the others fly on")
            link.command_velocity(np.zeros(3))  # what the vehicle gets if a setpoint gets through
            if heartbeat_recent and now - r.streams_requested_s > STREAMS_AGAIN_S \
                    and now - r.link_lost_since_s > STREAMS_AGAIN_S:
                # alive but silent: an autopilot that rebooted forgot its streams. Ask again
                # without waiting for the ACKs: the loop must keep supervising meanwhile
                if r.streams_requested_s < r.link_lost_since_s:
                    self.log(f"{r.name}: heartbeat but no position: asking for the telemetry streams again")
                r.streams_requested_s = now
                link.request_streams(wait=False)
            if now - r.link_lost_since_s > f.link_lost_abort_s:
                self.log(f"{r.name}: link lost for more than link_lost_abort_s = {f.link_lost_abort_s:g} s: "
                         "left to its own failsafe")
                return "link_lost"
            return False
        if r.link_lost_since_s is not None:  # back: read its state again before going on
            lost_for = now - r.link_lost_since_s
            r.link_lost_s += lost_for
            r.link_lost_since_s = None
            r.outage_end_s = now
            r.envelope.reset(state.vel_ned_mps)  # the acceleration limit from what it does now
            self.log(f"{r.name}: link back after {lost_for:.1f} s: {'armed' if state.armed else 'DISARMED'}, "
                     f"mode {state.mode}")
        if link.counters.stream_gaps != r.stream_gaps_seen:  # our setpoints stopped for a while
            r.stream_gaps_seen = link.counters.stream_gaps
            r.outage_end_s = now
        flavour = link.flavour
        if state.mode != flavour.velocity_mode:
            after_outage = r.outage_end_s is not None and now - r.outage_end_s <= OUTAGE_RESUME_WINDOW_S
            if flavour is PX4 and state.mode == flavour.hold_mode and f.resume_after_failsafe and after_outage:
                self.log(f"{r.name}: autopilot fell back to {state.mode} after the setpoint outage: re-entering "
                         f"{flavour.velocity_mode}")
                r.outage_end_s = None
                try:
                    await asyncio.to_thread(link.start_setpoints)  # PX4's warm-up: 1.5 s of setpoints
                except TakenOver as e:  # a pilot's mode meanwhile
                    self.log(f"{e}: giving it control")
                    return e.outcome
                r.envelope.reset(np.zeros(3))
                return False
            self.log(f"{r.name}: the autopilot switched to {state.mode}: giving it control")
            return "mode_changed"  # LAND and RTL were handed over above, as autopilot_failsafe
        return True

    def heading_known(self, r: VehicleRun, state: VehicleState, now: float) -> bool:
        """The sensor directions need the heading: without a fresh ATTITUDE (none yet, or none
        for telemetry_timeout_s) the vehicle holds. Yaw 0 taken on trust flew a vehicle facing
        south away from the source."""
        age = state.yaw_age_s(now)
        ok = age <= self.flight.telemetry_timeout_s
        if not ok:
            r.link.command_velocity(np.zeros(3))
            if not r.no_heading:
                self.log(f"{r.name}: NO HEADING ({'no ATTITUDE yet' if math.isinf(age) else f'ATTITUDE {age:.1f} s old'})"
                         ": holding")
        elif r.no_heading:
            self.log(f"{r.name}: heading back: resuming")
        r.no_heading = not ok
        return ok

"""GuidanceLoop: the one loop that flies a vehicle under a controller, on the control loop.

A seek and the flight home are both a Leg: a controller flown tick by tick until it is done,
the time is up, the run is aborted, the link is lost or the vehicle handed over. Each tick: the
link supervised, the state extrapolated to now, the sensors read (a seek), the controller asked,
the altitude held (here, once), the site's walls followed, the command passed through the
safety envelope and sent. No wait is longer than one control period, so an abort, the flight
time and the link are checked at least at the control rate whatever the sensors do.
"""

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from gasswarm.bridge.control_rate import ControlRate
from gasswarm.bridge.fleet_tick import FleetDecisions, FleetTicks
from gasswarm.bridge.link_supervision import LinkSupervisor
from gasswarm.bridge.outputs.flight_log import FlightLog
from gasswarm.bridge.reading_sharing import exchange_readings
from gasswarm.bridge.swarm_picture import HELD_OFF_MARGIN_M, SwarmPicture
from gasswarm.bridge.vehicle_run import VehicleRun
from gasswarm.bridge.wall_following import follow_walls
from gasswarm.config.flight import FlightConfig
from gasswarm.controllers.base import Controller
from gasswarm.core.clock import ScaledClock
from gasswarm.core.vehicle_state import VehicleState

# A seeking vehicle is queued at its stand-off, and its seek ends held_off, once another has
# ended at the source (found it, or queued there itself) and it has stood for STANDOFF_SETTLE_S
# within HELD_OFF_MARGIN_M of the separation it keeps from a vehicle ahead, held back by the
# separation layer: the demo's two waited 30-40 s for their no_progress rule before this, their
# commands swinging. Not held back, but standing within twice that margin of the finder itself:
# waiting there by its controller's choice (swarm_belief: the kept separation plus 0.5 m, 3.5 m
# at least, from its own estimate of the place, the finder up to 0.7 m from its own: where the two
# estimates agree, 0.8 m to spare at 3 m or 4 m kept); the turbulent demo's two waited for the
# flight time.
STANDOFF_SETTLE_S = 1.0
STANDOFF_SPEED_MPS = 0.5  # slower than this: it has stopped there, not passing through or pushed out
STANDOFF_ACTED_S = 1.0  # the separation layer changed its command this recently: it is held back


@dataclass(frozen=True)
class Leg:
    """One controlled flight: `what` for messages ("the seek", "the way home"); `seeking`: its
    sensors are read, readings shared, every tick logged and the source estimate kept (the flight
    home needs the position only)."""

    what: str
    controller: Controller
    seeking: bool


class GuidanceLoop:
    def __init__(self, flight: FlightConfig, clock: ScaledClock, supervisor: LinkSupervisor, picture: SwarmPicture,
                 runs: list[VehicleRun], abort: threading.Event, log: Callable[[str], None]) -> None:
        self.flight, self.clock, self.supervisor, self.picture = flight, clock, supervisor, picture
        self.runs, self.abort, self.log = runs, abort, log
        self.flight_log: FlightLog | None = None  # every seek tick, while a run has one
        self.t0 = 0.0  # the run's start (the flight log's time counts from it)
        self._runs_by_sysid: dict[int, VehicleRun] = {}
        self.control_rate = ControlRate(flight.control_rate_hz, log, clock.speedup)
        self.ticks = FleetTicks(clock, 1.0 / flight.control_rate_hz)
        self.decisions = FleetDecisions()

    async def fly(self, r: VehicleRun, leg: Leg) -> str:
        """Fly `r` under leg's controller; returns how it ended: the controller's outcome (a
        seek's held_off if a finished vehicle holds the spot ahead), 'aborted', 'timeout', or
        the supervisor's (link_lost, a hand-over)."""
        f = self.flight
        period = 1.0 / f.control_rate_hz
        wall = self.clock.wall
        # on-demand arrays (simulated) have no frame events: they run on the timer
        frame_ready = self._frame_event(r) if leg.seeking and f.control_trigger == "sensor" else None
        first = r.link.state()  # the envelope's acceleration limit counts from the measured velocity
        r.envelope.reset(None if first is None else first.vel_ned_mps)
        start = self.clock.now()
        r.holding = False  # a leg starts on its own: the last one's final stop is not a hold to resume from
        r.queued_since_s = None
        r.wall_held[...] = np.nan  # the way along a wall is chosen afresh each leg
        prev = None
        last_sent_s: float | None = None  # when the envelope last passed a command
        self.control_rate.begin(r.name)
        group = next((k for k, o in enumerate(self.runs) if o is r), 0)
        while True:
            now = self.clock.now()
            self.control_rate.tick(r.name, now)
            over = self._over(r, now - start, leg)
            if over:
                return over
            state = r.link.state()
            verdict = await self.supervisor.supervise(r, state, now)
            if isinstance(verdict, str):
                return verdict
            if not verdict or (leg.seeking and not self.supervisor.heading_known(r, state, now)):
                last_sent_s = None
                await asyncio.sleep(wall(period))
                continue
            # telemetry is a link latency old when it arrives: the sensors (on board) and the
            # safety layers work with where the vehicle is now
            here = state.extrapolated(now, r.link.latency_s)
            read_wall_s = time.perf_counter()
            frame = None
            if leg.seeking:
                frame = r.array.read(here, now)
                exchange_readings(r, self.runs, frame, now, self._by_sysid())
            if frame_ready is None:  # on the timer: with its group's, in one call
                cmd = await self.decisions.decide(leg.controller, frame, here)
                over = self._over(r, self.clock.now() - start, leg)  # a loop turn has passed
                if over:
                    return over
            else:  # on its own frames: a group of one, no loop turn to wait
                cmd = leg.controller.decide(frame, here)
            climb = np.clip(f.altitude_gain_per_s * (f.altitude_m - state.alt_rel_m), -f.max_climb_mps, f.max_climb_mps)
            wanted = np.array([0.0, 0.0, -climb]) if cmd.hold else np.array([*cmd.vel_ne_mps, -climb])
            with np.errstate(all="ignore"):  # a controller's inf or NaN is the envelope's to stop
                along = follow_walls(r.envelope.limits, here.pos_ne_m, wanted[:2], r.wall_held)
            followed = bool(np.all(np.isfinite(wanted[:2])) and not np.array_equal(along, wanted[:2]))
            wanted[:2] = along
            # the acceleration limit over the time that really passed (sensor-triggered ticks
            # come faster than the control period)
            dt_s = period if last_sent_s is None else max(now - last_sent_s, 0.0)
            vel, limits = self._envelope(r, wanted, here, now, dt_s)
            if followed:  # the command turned along a wall: logged and counted as a layer's
                limits = (*limits, "wall_follow")
                r.interventions["wall_follow"] = r.interventions.get("wall_follow", 0) + 1
            if r.abandoned:  # a hung controller came back after its vehicle was sent away
                return ""
            # sensor-to-setpoint latency: a tick that read the sensors
            r.link.command_velocity(vel, send_now=True, input_wall_s=read_wall_s if leg.seeking else None)
            last_sent_s = now
            if cmd.hold != r.holding:  # tell the operator why it stopped, and when it goes on
                r.holding = cmd.hold
                if not cmd.done:
                    self.log(f"{r.name}: {'holding: ' + cmd.reason if cmd.hold else 'resuming: ' + cmd.reason}")
            r.track.append(state.pos_ne_m)
            r.track_t_s.append(now - self.t0)
            if leg.seeking:
                r.seek_points = len(r.track)
                if prev is not None:
                    r.path_length_m += float(np.linalg.norm(state.pos_ne_m - prev))
                prev = state.pos_ne_m
                r.last_state, r.last_level, r.last_reason = state, frame.mean_valid(), cmd.reason
                if r.last_level > r.best_level:
                    r.best_level, r.best_ne_m = r.last_level, here.pos_ne_m
                r.seek_time_s = now - start
                self.flight_log.write(r.log_row(now - self.t0, state, frame, vel, cmd, limits))
            if cmd.done:
                return self._ended(r, leg, cmd, here, now) if leg.seeking else cmd.outcome
            if leg.seeking:
                blocker = self._queued_behind(r, here, state, now)
                if blocker:
                    r.held_off_by, r.at_source = blocker, True
                    self.log(f"{r.name}: at its stand-off behind {blocker}, which holds the spot ahead (the source "
                             f"is found): stopping after {r.seek_time_s:.1f} s, {r.path_length_m:.1f} m flown")
                    return "held_off"
            if frame_ready is not None:
                # the next complete sensor frame, or one control period from this decision,
                # whichever comes first (a fixed schedule advanced per frame ran ahead of the
                # clock at 50 Hz frames and then slept through a silent board and an abort)
                try:
                    await asyncio.wait_for(frame_ready.wait(), wall(max(now + period - self.clock.now(), 0.0)))
                except asyncio.TimeoutError:
                    pass
                frame_ready.clear()
            else:  # with its group of the vehicles on the timer (late: at its next tick, no burst to catch up)
                await self.ticks.next(group, self.ticks.groups(len(self.runs)))

    def _by_sysid(self) -> dict[int, VehicleRun]:
        """The runs by sysid, rebuilt only when the list has grown (it is filled before the flights)."""
        if len(self._runs_by_sysid) != len(self.runs):
            self._runs_by_sysid = {o.link.sysid: o for o in self.runs}
        return self._runs_by_sysid

    def _over(self, r: VehicleRun, elapsed_s: float, leg: Leg) -> str:
        """'aborted', 'timeout' (out of max_flight_time_s), or '' to fly on."""
        if self.abort.is_set():
            return "aborted"
        if elapsed_s > self.flight.max_flight_time_s:
            self.log(f"{r.name}: no result within max_flight_time_s = {self.flight.max_flight_time_s:g} s {leg.what}")
            return "timeout"
        return ""

    def _ended(self, r: VehicleRun, leg: Leg, cmd, here: VehicleState, now: float) -> str:
        """A seek's controller is done: its outcome, unless it got no closer because a vehicle
        that is done holds the spot ahead (held_off)."""
        r.at_source = cmd.outcome == "source_found"
        blocker = self.picture.held_off_by(r, here, now) if cmd.outcome == "no_progress" else None
        if blocker:
            r.held_off_by, r.at_source = blocker, self.picture.is_at_source(blocker)
            self.log(f"{r.name}: held off by {blocker}, which holds the spot ahead: stopping "
                     f"after {r.seek_time_s:.1f} s, {r.path_length_m:.1f} m flown")
            return "held_off"
        self.log(f"{r.name}: {cmd.reason} after {r.seek_time_s:.1f} s, {r.path_length_m:.1f} m flown")
        return cmd.outcome

    def _queued_behind(self, r: VehicleRun, here: VehicleState, state: VehicleState, now: float) -> str | None:
        """The vehicle r queues behind at its stand-off once the source is found: one that ended
        its seek at the source (found it, or queued there itself; a peer, by its bridge's
        announcement), r within reach of it and held back for STANDOFF_SETTLE_S (or, not held
        back, the finder itself within twice the margin: r waits there by its own choice), no
        longer pushed out (at least min_separation_m plus half the buffer from every vehicle,
        slower than STANDOFF_SPEED_MPS); else None. (Any neighbour
        ahead by its reading, as the no_progress end judges it, stopped a cluster of ten 30 m out
        on ArduCopter SITL: out of the plume they all read alike.)"""
        limits = r.envelope.limits
        blocker = None
        if (limits.min_separation_m and float(np.hypot(*state.vel_ned_mps[:2])) < STANDOFF_SPEED_MPS
                and (r.nearest_m is None or r.nearest_m >= limits.min_separation_m + 0.5 * limits.separation_buffer_m)
                and self.picture.source_found(r, now)):
            keep = limits.min_separation_m + limits.separation_buffer_m
            if now - r.separation_acted_s <= STANDOFF_ACTED_S:
                blocker = self.picture.held_off_by(r, here, now, reach_m=keep + HELD_OFF_MARGIN_M,
                                                    at_source_only=True)
            else:  # behind no queue of vehicles merely slow near it: the finder only
                blocker = self.picture.held_off_by(r, here, now, reach_m=keep + 2 * HELD_OFF_MARGIN_M,
                                                    finder_only=True)
        if blocker is None:
            r.queued_since_s = None
            return None
        if r.queued_since_s is None:
            r.queued_since_s = now
        return blocker if now - r.queued_since_s >= STANDOFF_SETTLE_S else None

    def _frame_event(self, r: VehicleRun) -> asyncio.Event | None:
        """An event the array's reader sets on each complete frame; None for arrays sampled on
        demand (simulated), which run on the timer."""
        if not r.array.supports_frame_events:
            return None
        event, loop = asyncio.Event(), asyncio.get_running_loop()
        r.array.add_frame_listener(lambda: loop.call_soon_threadsafe(event.set))
        return event

    def _envelope(self, r: VehicleRun, wanted: np.ndarray, state: VehicleState, now: float, dt_s: float):
        """The command through r's safety envelope, and the bookkeeping of what it did: which
        layers acted, the nearest vehicle, each breach (logged on its first tick)."""
        neighbours, give_way, ids, radii = self.picture.neighbours(r, now, state.pos_ned_m[:2],
                                                                   r.envelope.separation_range_m)
        result = r.envelope.apply(wanted, state.pos_ned_m, state.alt_rel_m, neighbours, dt_s, give_way, ids, radii)
        for layer in result.acted:
            r.interventions[layer] = r.interventions.get(layer, 0) + 1
        if "separation" in result.acted:
            r.separation_acted_s = now
        known = neighbours[radii == 0]  # where they are, not a silent peer's disc of where it may be
        nearest = self.picture.nearest_m(r, now, state.pos_ned_m[:2])
        if nearest is not None:  # as the envelope saw it: the log shows what the layer worked from
            r.nearest_m = nearest
            r.closest_m = min(r.closest_m, r.nearest_m)
        now_breaching = set()
        for kind, text in r.envelope.violations(state.pos_ned_m, state.alt_rel_m, known):
            now_breaching.add(kind)
            if kind not in r.breaching:  # log the first tick of each breach, count them all
                self.log(f"{r.name}: SAFETY VIOLATION: {text}")
            r.violations[kind] = r.violations.get(kind, 0) + 1
        r.breaching = now_breaching
        return result.vel_ned_mps, result.acted

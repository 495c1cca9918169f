"""SwarmRunner: flies every vehicle of a scenario, one decentralised control loop each.

Each vehicle's loop sees only its own sensors and its own telemetry (as in the paper); the
runner only starts them, watches them, and collects the log, the plot and the summary. A thread
per vehicle takes it through the blocking steps (connect, take-off, landing); the seek phase is
a coroutine per vehicle on one control loop, and every link's I/O runs on one I/O loop
(loop_thread.py says why: at 50 vehicles, thread switching was the bridge's latency). Any
failure or interruption puts every vehicle still flying into a safe state (stop, then land or
RTL per `safety.safe_action`).

Between controller and link every command passes the safety envelope (speed, acceleration,
separation from the others' shared positions, geofence, altitude band). Each loop supervises
its link: without fresh telemetry the vehicle is held and marked lost while the rest fly on;
when telemetry returns its state is read again (armed? which mode?) before setpoints resume.
"""

from __future__ import annotations

import asyncio
import math
import concurrent.futures
import json
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from gasswarm.bridge.sensors.can_array import CanSensorArray
from gasswarm.bridge.outputs.flight_log import FlightLog
from gasswarm.bridge.gcs.relay import GcsRelay, RelaySettings
from gasswarm.bridge.link.loop_thread import LoopThread
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.settings import LinkSettings, PeerPolicy
from gasswarm.bridge.link.vehicle_link import LinkError
from gasswarm.bridge.link_supervision import LinkSupervisor
from gasswarm.bridge.safety_envelope import SafetyEnvelope
from gasswarm.bridge.sensors.sensor_array import SensorArray
from gasswarm.bridge.sensors.simulated_array import SimulatedSensorArray
from gasswarm.bridge.swarm_picture import SwarmPicture
from gasswarm.bridge.outputs.trajectory_plot import plot_trajectories
from gasswarm.bridge.vehicle_run import HANDED_OVER, VehicleRun
from gasswarm.config import ScenarioConfig
from gasswarm.core.clock import ScaledClock
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.mavlink.shared_reading import SHARE_PERIOD_S
from gasswarm.mavlink.tlog import TlogWriter
from gasswarm.autopilots.mock.process import MockAutopilotProcess


CONTROL_BEAT_S = 0.1  # the control loop marks itself alive this often (vehicle seconds)
ARRIVE_HOME_M = 0.5  # on_source rtl: this close to the launch spot, it lands
POSITION_AFTER_S = 2.0  # vehicle seconds for the first position after disarming (streamed at 10 Hz)


class ControlStalled(RuntimeError):
    """The control loop stopped running: a controller hangs (every vehicle's decisions wait)."""


class SwarmRunner:
    def __init__(self, cfg: ScenarioConfig, out_dir: Path | None = None, live: bool = True,
                 log: Callable[[str], None] | None = None) -> None:
        self.cfg = cfg
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.run_dir = Path(out_dir or cfg.output.dir) / f"{cfg.name}-{stamp}"
        self.live = live
        self.clock = ScaledClock(cfg.autopilot.speedup)
        self.frame = cfg.origin.build()
        self.plume = cfg.plume.build()
        self.abort = threading.Event()
        self.interrupted = False
        self.messages: list[str] = []
        self._log_fn = log or (lambda m: print(m, file=sys.stderr, flush=True))
        self._log_lock = threading.Lock()
        self.runs: list[VehicleRun] = []
        self.tlogs: dict[str, str] = {}  # vehicle name -> its .tlog
        self.gcs: GcsRelay | None = None  # the ground stations beside the bridge (gcs.outputs)
        self.flight_log: FlightLog | None = None
        self.t0 = 0.0
        self.mock_stats: dict | None = None
        self.mock_process: MockAutopilotProcess | None = None  # while a run has one
        self.picture = SwarmPicture(self.runs)  # where every vehicle is, for every control loop
        self.supervisor = LinkSupervisor(cfg.flight, self.log)
        self.io: LoopThread | None = None  # every link's I/O, while a run has links
        self.control: LoopThread | None = None  # every vehicle's seek phase
        self._control_alive_s = 0.0  # clock time the control loop last ran

    def log(self, text: str) -> None:
        # every vehicle's thread and both loops log: one line at a time (print() writes the text
        # and its newline separately, so two at once came out on one line)
        with self._log_lock:
            self.messages.append(text)
            if not self.live:
                self._log_fn(text)

    # ------------------------------------------------------------------ setup
    def _connections(self, autopilots) -> list[tuple[str, int]]:
        if autopilots is None:
            return [(v.connection, v.sysid) for v in self.cfg.vehicles]
        ports = autopilots.start()
        return [(p["connection"], p["sysid"]) for p in ports]

    def _autopilots(self):
        """What the runner starts for the vehicles to fly on: the mock, SITL instances, or nothing
        (external autopilots). Anything it returns has start() -> connections, and stop()."""
        if self.cfg.autopilot.kind == "sitl":
            return self.cfg.sitl_swarm(self.run_dir / "sitl")
        self.mock_process = self._mock()
        return self.mock_process

    def _mock(self) -> MockAutopilotProcess | None:
        ap = self.cfg.autopilot
        if ap.kind != "mock":
            return None
        keys = {v.sysid: v.signing.key() for v in self.cfg.vehicles if v.signing is not None}
        return MockAutopilotProcess(ap.options(), [v.start_ne_m for v in self.cfg.vehicles],
                                    [v.sysid for v in self.cfg.vehicles], self.frame, keys)

    def _build_runs(self, connections: list[tuple[str, int]]) -> None:
        cfg = self.cfg
        geometry = cfg.sensors.build_geometry()
        seeds = np.random.SeedSequence(cfg.seed).spawn(len(cfg.vehicles))
        limits = cfg.safety.build()
        peers = PeerPolicy(frozenset(p.sysid for p in cfg.peers),
                           {p.sysid: p.signing.key() for p in cfg.peers if p.signing is not None},
                           speed_bound_mps=cfg.safety.max_speed_mps)
        self.io = LoopThread(f"{cfg.name}-io", log=self.log)
        self.control = LoopThread(f"{cfg.name}-control", log=self.log)
        self._control_alive_s = self.clock.now()
        self.control.call_soon(self._control_beat)
        if cfg.gcs.outputs:
            self.gcs = GcsRelay(self._relay_settings(), log=self.log)
            self.gcs.open()
        for vcfg, (conn, sysid), seed in zip(cfg.vehicles, connections, seeds):
            settings = LinkSettings(setpoint_rate_hz=cfg.flight.setpoint_rate_hz,
                                    velocity_bias_tau_s=cfg.flight.velocity_bias_tau_s,
                                    signing_key=vcfg.signing.key() if vcfg.signing else None, peers=peers,
                                    max_speed_mps=cfg.safety.max_speed_mps, max_climb_mps=cfg.safety.max_climb_mps)
            tlog = TlogWriter(self.run_dir / f"{vcfg.name}.tlog") if cfg.output.tlog else None
            if tlog is not None:
                self.tlogs[vcfg.name] = str(tlog.path)
            link = MavlinkVehicle(vcfg.name, conn, sysid, self.frame, self.clock, settings, log=self.log,
                                  io_loop=self.io, tlog=tlog, forward=self.gcs.from_vehicle if self.gcs else None)
            if self.gcs is not None:
                self.gcs.attach(sysid, link)
            self.runs.append(VehicleRun(vcfg.name, link, self._sensor_array(vcfg, geometry, seed),
                                        cfg.controller.build(geometry), envelope=SafetyEnvelope(limits, sysid)))

    def _relay_settings(self) -> RelaySettings:
        g, cfg = self.cfg.gcs, self.cfg
        signed = g.resolved_auth(any(v.signing is not None for v in cfg.vehicles)) == "signed"
        return RelaySettings(tuple(g.outputs), g.signing.key() if signed else None, tuple(g.allow_from),
                             tuple(g.forward), g.max_clients, g.client_timeout_s, g.rate_hz,
                             frozenset(v.sysid for v in cfg.vehicles) | frozenset(p.sysid for p in cfg.peers))

    def _sensor_array(self, vcfg, geometry, seed) -> SensorArray:
        sens = self.cfg.sensors
        if sens.kind == "can":
            return CanSensorArray(sens.bus.kwargs(vcfg.can_channel), sens.protocol(vcfg.can_node_id),
                                  [s.build() for s in sens.sensors], self.clock, sens.stale_s, sens.stuck_s,
                                  sens.board_timeout_s, log=self.log, name=f"{vcfg.name} sensors")
        dynamics = sens.dynamics.build() if sens.dynamics else None
        return SimulatedSensorArray(geometry, self.plume, sens.noise_sigma, np.random.default_rng(seed), dynamics,
                                    sens.anemometer_sigma_mps)

    # ------------------------------------------------------------------ flight
    def run(self) -> dict:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "config.json").write_text(self.cfg.model_dump_json(indent=2))
        log_path = self.run_dir / f"flight_log.{self.cfg.output.log_format}"
        self.flight_log = FlightLog(log_path, self.cfg.output.log_format)
        threads: list[threading.Thread] = []
        autopilots = None
        try:
            autopilots = self._autopilots()
            self._build_runs(self._connections(autopilots))
            self.t0 = self.clock.now()
            for r in self.runs:
                t = threading.Thread(target=self._fly, args=(r,), name=f"fly-{r.name}", daemon=True)
                t.start()
                threads.append(t)
            self._watch(threads)
        except KeyboardInterrupt:
            self.interrupted = True
            self.log("interrupted: stopping and landing every vehicle")
        finally:
            self.abort.set()
            for t in threads:
                t.join(timeout=self.clock.wall(60) + 5)
            if self.gcs is not None:
                self.gcs.close()
            for r in self.runs:
                r.link.close()
                r.array.close()
            for loop in (self.control, self.io):
                if loop is not None:
                    loop.close()
            self.flight_log.close()
            if autopilots is not None:
                autopilots.stop()
                self.mock_stats = getattr(autopilots, "stats", None)
        return self._finish(log_path)

    def _watch(self, threads: list[threading.Thread]) -> None:
        if not self.live:
            while any(t.is_alive() for t in threads):
                time.sleep(0.1)
            return
        from rich.console import Console
        from rich.live import Live

        from gasswarm.bridge.outputs.live_view import render

        console = Console(stderr=True)
        with Live(render(self.runs, 0.0), console=console, refresh_per_second=4) as live:
            shown = 0
            while any(t.is_alive() for t in threads):
                time.sleep(0.25)
                for m in self.messages[shown:]:
                    live.console.print(m)
                shown = len(self.messages)
                live.update(render(self.runs, self.clock.now() - self.t0))
            for m in self.messages[shown:]:
                live.console.print(m)

    def _fly(self, r: VehicleRun) -> None:
        """One vehicle, start to finish. Never raises: errors are recorded and the vehicle landed."""
        try:
            r.phase = "connecting"
            r.link.connect()
            if not self.abort.is_set():
                r.phase = "take-off"
                r.link.prepare_flight(self.cfg.flight.altitude_m, ready=lambda: self._peers_heard(r))
                climbed = r.link.state()  # straight up from the launch spot
                r.launch_ne_m = None if climbed is None else climbed.pos_ne_m.copy()
            if not self.abort.is_set():
                r.phase = "seeking"
                self._run_watched(r, self._seek(r))
            else:
                r.outcome = "aborted"
            if r.outcome in HANDED_OVER:  # the autopilot (or its pilot) has it: don't fight it
                r.link.stop_setpoints()
                r.phase = "handed over"
                return
            r.link.command_velocity(np.zeros(3))
            if r.outcome == "link_lost":
                r.phase = "lost"
                self._safe_state(r)
                return
            if r.outcome == "source_found":
                self._report_source(r)
            if r.link.armed:
                # a finished search ends as flight.on_source says; an aborted one takes the
                # configured safe action; any other end lands where it is
                action = "land"
                if r.outcome == "aborted":
                    action = self.cfg.safety.safe_action
                elif r.outcome == "source_found":
                    action = self._on_source(r)
                if action == "rtl" and r.outcome == "source_found":
                    action = self._return_home(r)
                    if action is None:  # handed over on the way: the autopilot or its pilot has it
                        r.link.stop_setpoints()
                        r.last_state = r.link.state() or r.last_state
                        r.phase = "handed over"
                        return
                r.phase = "returning" if action == "rtl" else "landing"
                self._send_away(r, action)
                r.link.wait_disarmed()
                self._wait_position_after(r, self.clock.now())
            r.last_state = r.link.state() or r.last_state
            r.phase = "landed"
        except LinkError as e:
            r.error = str(e)
            r.phase = "failed"
            self.log(f"{r.name}: {e}")
            self._safe_state(r)
        except Exception as e:  # a bug must still leave the vehicle safe
            r.error = f"{type(e).__name__}: {e}"
            r.phase = "failed"
            self.log(f"{r.name}: internal error: {r.error}")
            self._safe_state(r)

    def _peers_heard(self, r: VehicleRun) -> None:
        """Before arming: every peer the scenario names (one bridge per drone) heard on the link,
        bounded by flight.peer_wait_s; else LinkError. A bridge that hears none of them (a router
        that does not join the links, keys that differ) would fly without separation from them."""
        peers = {p.sysid: p.name for p in self.cfg.peers}
        if not peers:
            return
        wait_s = self.cfg.flight.peer_wait_s
        start = next_log = self.clock.now()
        while not self.abort.is_set():
            missing = sorted(set(peers) - set(r.link.peers()))
            if not missing:
                self.log(f"{r.name}: every peer heard ({', '.join(peers.values())}): arming")
                return
            now = self.clock.now()
            c = r.link.counters
            refused = (f"refused so far: {c.unsigned_rejected} unsigned, {c.bad_signature} badly signed, "
                       f"{c.unknown_peer} from vehicles the scenario does not name")
            names = ", ".join(f"{peers[s]} (sysid {s})" for s in missing)
            if now - start > wait_s:
                raise LinkError(f"{r.name}: no telemetry from {names} within flight.peer_wait_s = {wait_s:g} s "
                                f"({refused}): refusing to take off without separation from them. Does the router "
                                "join every drone's link, and does every bridge have every vehicle's key?")
            if now >= next_log:
                self.log(f"{r.name}: NOT ARMING until every peer is heard: waiting for {names}; {refused}")
                next_log = now + 10.0
            self.clock.sleep(0.2)

    def _report_source(self, r: VehicleRun) -> None:
        """The vehicle's estimate of the source (where its reading peaked) to the operator: the
        log, and a STATUSTEXT a GCS shows."""
        if r.best_ne_m is None:
            return
        n, e = (float(x) for x in r.best_ne_m)
        self.log(f"{r.name}: SOURCE at N {n:.1f} m E {e:.1f} m (reading {r.best_level:.1f})")
        r.link.announce(f"{r.name} source N{n:.1f} E{e:.1f} m lvl {r.best_level:.0f}")

    def _on_source(self, r: VehicleRun) -> str:
        """flight.on_source for a vehicle that found the source: 'land' or 'rtl' now; 'hover'
        holds it in place (streaming zero) until every seek has ended, then lands it."""
        choice = self.cfg.flight.on_source
        if choice != "hover":
            return choice
        r.phase = "hovering"
        while not self.abort.is_set() and any(o.phase in ("waiting", "connecting", "take-off", "seeking")
                                               for o in self.runs):
            r.link.command_velocity(np.zeros(3))  # hold; the others keep their distance from it
            self.clock.sleep(0.2)
        return "land" if not self.abort.is_set() else self.cfg.safety.safe_action

    def _return_home(self, r: VehicleRun) -> str | None:
        """on_source rtl, flown by the bridge: home at the flight altitude through the safety
        envelope, as a peer the others slide past, then 'land' there. The autopilot's own RTL
        knows nothing of the swarm: on the mock it flew the finder back through the queue
        behind it, 1.5 m from a vehicle that was waiting at its stand-off. Returns the action
        that follows ('land'; the safe action if the flight home failed), or None: handed over."""
        if r.launch_ne_m is None:
            r.returned = "no_home"
            return self.cfg.safety.safe_action
        found = r.outcome
        r.outcome, r.phase = "", "returning"
        try:
            self._run_watched(r, self._fly_home(r))
        finally:
            r.returned, r.outcome = r.outcome or "home", found
        self.log(f"{r.name}: return {'home' if r.returned == 'home' else 'ended: ' + r.returned}")
        if r.returned in HANDED_OVER:
            return None
        return "land" if r.returned == "home" else self.cfg.safety.safe_action

    def _start_flight(self, r: VehicleRun) -> float:
        """A controlled flight begins: the envelope's acceleration limit counts from the
        vehicle's measured velocity. Returns the start time."""
        first = r.link.state()
        r.envelope.reset(None if first is None else first.vel_ned_mps)
        return self.clock.now()

    def _flight_over(self, r: VehicleRun, elapsed_s: float, what: str) -> bool:
        """Aborted, or out of max_flight_time_s: r.outcome says which."""
        if self.abort.is_set():
            r.outcome = "aborted"
        elif elapsed_s > self.cfg.flight.max_flight_time_s:
            r.outcome = "timeout"
            self.log(f"{r.name}: no result within max_flight_time_s = {self.cfg.flight.max_flight_time_s:g} s {what}")
        return r.outcome in ("aborted", "timeout")

    async def _fly_home(self, r: VehicleRun) -> None:
        """Towards the launch spot at the flight altitude until within ARRIVE_HOME_M, each
        command through the envelope; supervised like the seek. Ends with r.outcome empty at
        home, else why not ('aborted', 'timeout', 'link_lost', a hand-over)."""
        f = self.cfg.flight
        period = 1.0 / f.control_rate_hz
        start = last_sent_s = self._start_flight(r)
        while True:
            now = self.clock.now()
            if self._flight_over(r, now - start, "on the way home"):
                return
            state = r.link.state()
            if not await self.supervisor.supervise(r, state, now):
                if r.outcome:
                    return
                last_sent_s = None
            else:
                here = state.extrapolated(now, r.link.latency_s)
                to_home = r.launch_ne_m - here.pos_ne_m
                dist = float(np.linalg.norm(to_home))
                if dist <= ARRIVE_HOME_M:
                    return
                speed = min(f.return_speed_mps, f.altitude_gain_per_s * dist)  # slows into the spot
                climb = np.clip(f.altitude_gain_per_s * (f.altitude_m - state.alt_rel_m), -f.max_climb_mps,
                                f.max_climb_mps)
                wanted = np.array([*(to_home / dist * speed), -climb])
                dt_s = period if last_sent_s is None else max(now - last_sent_s, 0.0)
                vel, _ = self._envelope(r, wanted, here, now, dt_s)
                if r.abandoned:
                    return
                r.link.command_velocity(vel, send_now=True)
                last_sent_s = now
                r.track.append(state.pos_ne_m)
            await asyncio.sleep(self.clock.wall(period))

    def _wait_position_after(self, r: VehicleRun, since_s: float, timeout_s: float = POSITION_AFTER_S) -> None:
        """Until a position received after `since_s` (bounded): the disarming HEARTBEAT can come
        before the position of the touchdown (a mock or SITL that fell behind sends both in one
        burst), and the one before it is still in the air (a loaded CI run: landed false)."""
        deadline = self.clock.now() + timeout_s
        while self.clock.now() < deadline:
            s = r.link.state()
            if s is not None and s.time_s > since_s:
                return
            self.clock.sleep(0.05)

    def _safe_state(self, r: VehicleRun) -> None:
        try:
            state = r.link.state()
            if state is not None and state.armed:
                r.link.command_velocity(np.zeros(3))
                self._send_away(r, self.cfg.safety.safe_action)
                self.log(f"{r.name}: commanded to {self.cfg.safety.safe_action}")
        except Exception as e:  # noqa: BLE001 - the link may be the thing that failed
            self.log(f"{r.name}: could not command a safe state: {e}")

    @staticmethod
    def _send_away(r: VehicleRun, action: str) -> None:
        """LAND where it is, or RTL; without waiting for the touchdown."""
        if action == "rtl":
            r.link.return_to_launch()
        else:
            r.link.land(wait=False)

    def _control_beat(self) -> None:
        """On the control loop: it is alive. A controller that blocks stops these beats."""
        self._control_alive_s = self.clock.now()
        self.control.call_later(self.clock.wall(CONTROL_BEAT_S), self._control_beat)

    def _run_watched(self, r: VehicleRun, flight) -> None:
        """Run one vehicle's controlled flight (a coroutine: the seek, the way home) on the
        control loop and wait for it, watching the loop: silent for control_stall_s, it is given
        up (ControlStalled: the vehicle takes the safe action from this thread, over the links,
        which run on the I/O loop)."""
        stall_s = self.cfg.flight.control_stall_s
        future = self.control.submit(flight)
        while True:
            try:
                return future.result(self.clock.wall(min(stall_s / 4, 1.0)))
            except concurrent.futures.TimeoutError:
                silent_s = self.clock.now() - self._control_alive_s
                if silent_s > stall_s:
                    r.abandoned = True
                    future.cancel()
                    raise ControlStalled(f"the control loop has not run for {silent_s:.1f} s "
                                         f"(control_stall_s = {stall_s:g}): a controller hangs") from None

    def _exchange_readings(self, r: VehicleRun, frame, now: float) -> None:
        """Share this vehicle's level (its highest valid reading) every SHARE_PERIOD_S as a
        NAMED_VALUE_FLOAT, and hand the controller what it has heard from the others: the
        level and where that vehicle was (its position report: heard on the link with one
        bridge per drone, from its own run with one bridge for all)."""
        if not hasattr(r.controller, "hear"):
            return
        if now - r.shared_s >= SHARE_PERIOD_S and frame.valid.any():
            r.shared_s = now
            buf = r.link.share_reading(float(frame.values[frame.valid].max()))
            if buf is not None:
                r.readings_shared += 1
                for other in self.runs:
                    if other is not r:
                        other.link.hear_shared(buf)
        heard = r.link.peer_readings()
        peers = r.link.peers()
        for sysid, (value, when) in heard.items():
            if when <= r.heard_s.get(sysid, -math.inf):
                continue
            r.heard_s[sysid] = when
            pos = peers[sysid].state.pos_ne_m if sysid in peers else next(
                (o.last_state.pos_ne_m for o in self.runs if o.link.sysid == sysid and o.last_state is not None), None)
            if pos is not None:
                r.controller.hear(sysid, pos[:2], value)
                r.readings_heard[sysid] = r.readings_heard.get(sysid, 0) + 1

    async def _seek(self, r: VehicleRun) -> None:
        """The seek phase of one vehicle, on the control loop: sense, decide, pass the safety
        envelope, send; until the controller is done, the time is up, or the link is lost.
        No wait is longer than one control period, so an abort, the flight time and the link
        are checked at least at the control rate whatever the sensors do."""
        f = self.cfg.flight
        period = 1.0 / f.control_rate_hz
        wall = self.clock.wall
        # on-demand arrays (simulated) have no frame events: they run on the timer
        frame_ready = self._frame_event(r) if f.control_trigger == "sensor" else None
        start = next_tick = self._start_flight(r)
        prev = None
        last_sent_s: float | None = None  # when the envelope last passed a command
        while True:
            now = self.clock.now()
            if self._flight_over(r, now - start, "of the seek"):
                return
            state = r.link.state()
            if not await self.supervisor.supervise(r, state, now) or not self.supervisor.heading_known(r, state, now):
                if r.outcome:
                    return
                last_sent_s = None
                next_tick = self.clock.now() + period
                await asyncio.sleep(wall(period))
                continue
            # telemetry is a link latency old when it arrives: the sensors (on board) and the
            # safety layers work with where the vehicle is now
            here = state.extrapolated(now, r.link.latency_s)
            read_wall_s = time.perf_counter()
            frame = r.array.read(here, now)
            self._exchange_readings(r, frame, now)
            cmd = r.controller.decide(frame, here)
            climb = np.clip(f.altitude_gain_per_s * (f.altitude_m - state.alt_rel_m), -f.max_climb_mps, f.max_climb_mps)
            wanted = np.array([0.0, 0.0, -climb]) if cmd.hold else np.array([*cmd.vel_ne_mps, -climb])
            # the acceleration limit over the time that really passed (sensor-triggered ticks
            # come faster than the control period)
            dt_s = period if last_sent_s is None else max(now - last_sent_s, 0.0)
            vel, limits = self._envelope(r, wanted, here, now, dt_s)
            if r.abandoned:  # a hung controller came back after its vehicle was sent away
                return
            r.link.command_velocity(vel, send_now=True, input_wall_s=read_wall_s)
            last_sent_s = now
            if cmd.hold != r.holding:  # tell the operator why it stopped, and when it goes on
                r.holding = cmd.hold
                if not cmd.done:
                    self.log(f"{r.name}: {'holding: ' + cmd.reason if cmd.hold else 'resuming: ' + cmd.reason}")
            if prev is not None:
                r.path_length_m += float(np.linalg.norm(state.pos_ne_m - prev))
            prev = state.pos_ne_m
            r.track.append(state.pos_ne_m)
            r.last_state, r.last_level, r.last_reason = state, frame.mean_valid(), cmd.reason
            if r.last_level > r.best_level:
                r.best_level, r.best_ne_m = r.last_level, here.pos_ne_m
            r.seek_time_s = now - start
            self.flight_log.write(r.log_row(now - self.t0, state, frame, vel, cmd, limits))
            if cmd.done:
                r.outcome = cmd.outcome
                blocker = self.picture.held_off_by(r, here, now) if cmd.outcome == "no_progress" else None
                if blocker:  # it got no closer because a vehicle that is done holds the spot
                    r.outcome = "held_off"
                    self.log(f"{r.name}: held off by {blocker}, which holds the spot ahead: stopping "
                             f"after {r.seek_time_s:.1f} s, {r.path_length_m:.1f} m flown")
                else:
                    self.log(f"{r.name}: {cmd.reason} after {r.seek_time_s:.1f} s, {r.path_length_m:.1f} m flown")
                return
            if frame_ready is not None:
                # the next complete sensor frame, or one control period from this decision,
                # whichever comes first (a fixed schedule advanced per frame ran ahead of the
                # clock at 50 Hz frames and then slept through a silent board and an abort)
                try:
                    await asyncio.wait_for(frame_ready.wait(), wall(max(now + period - self.clock.now(), 0.0)))
                except asyncio.TimeoutError:
                    pass
                frame_ready.clear()
            else:
                next_tick = max(next_tick + period, self.clock.now())  # late: no burst to catch up
                await asyncio.sleep(wall(max(next_tick - self.clock.now(), 0.0)))

    def _frame_event(self, r: VehicleRun) -> asyncio.Event | None:
        """An event the array's reader sets on each complete frame; None for arrays sampled on
        demand (simulated), which run on the timer."""
        if not r.array.supports_frame_events:
            return None
        event, loop = asyncio.Event(), asyncio.get_running_loop()
        r.array.add_frame_listener(lambda: loop.call_soon_threadsafe(event.set))
        return event

    def _envelope(self, r: VehicleRun, wanted: np.ndarray, state: VehicleState, now: float, dt_s: float):
        neighbours, give_way, ids, radii = self.picture.neighbours(r, now)
        result = r.envelope.apply(wanted, state.pos_ned_m, state.alt_rel_m, neighbours, dt_s, give_way, ids, radii)
        for layer in result.acted:
            r.interventions[layer] = r.interventions.get(layer, 0) + 1
        if "separation" in result.acted:
            r.separation_acted_s = now
        known = neighbours[radii == 0]  # where they are, not a silent peer's disc of where it may be
        if len(known):  # as the envelope saw it: the log shows what the layer worked from
            r.nearest_m = float(np.min(np.hypot(*(known[:, :2] - state.pos_ned_m[:2]).T)))
            r.closest_m = min(r.closest_m, r.nearest_m)
        breaches = r.envelope.violations(state.pos_ned_m, state.alt_rel_m, known)
        now_breaching = set()
        for kind, text in breaches:
            now_breaching.add(kind)
            if kind not in r.breaching:  # log the first tick of each breach, count them all
                self.log(f"{r.name}: SAFETY VIOLATION: {text}")
            r.violations[kind] = r.violations.get(kind, 0) + 1
        r.breaching = now_breaching
        return result.vel_ned_mps, result.acted

    # ------------------------------------------------------------------ results
    def _finish(self, log_path: Path) -> dict:
        tracks = {r.name: np.array(r.track).reshape(-1, 2) for r in self.runs}
        plot_path = None
        if any(len(t) for t in tracks.values()):
            plot_path = plot_trajectories(self.run_dir / "trajectories.png", self.plume, tracks,
                                          self.cfg.flight.altitude_m, f"{self.cfg.name}: {self.cfg.controller.kind}")
        summary = {"scenario": self.cfg.name, "run_dir": str(self.run_dir), "flight_log": str(log_path),
                   "log_lines": self.flight_log.lines, "plot": str(plot_path) if plot_path else None,
                   "tlogs": self.tlogs,
                   "source_ne_m": [float(x) for x in self.plume.source_ne_m],
                   "vehicles": [r.summary(self.plume.source_ne_m) for r in self.runs],
                   "final_separation_m": self.picture.final_separation(),
                   "gcs": self.gcs.stats() if self.gcs is not None else None,
                   "autopilot": self.mock_stats}
        (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary

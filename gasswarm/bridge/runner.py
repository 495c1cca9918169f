"""SwarmRunner: flies every vehicle of a scenario through its mission, one decentralised
control loop each.

Each vehicle's loop sees only its own sensors and its own telemetry (as in the paper); the
runner starts what the config wires (wiring.py), takes each vehicle through its phases
(mission.py: connect, take-off, seek, then land, hover or fly home, on a thread per vehicle for
the blocking steps), and collects the log, the plot and the summary. The seek and the flight
home are legs of the one guidance loop (guidance.py), coroutines on one control loop under a
stall watchdog (control_watch.py); every link's I/O runs on one I/O loop (loop_thread.py says
why: at 50 vehicles, thread switching was the bridge's latency). Any failure or interruption
puts every vehicle still flying into a safe state (stop, then land or RTL per
`safety.safe_action`).
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from gasswarm.bridge import wiring
from gasswarm.bridge.control_watch import ControlStalled, ControlWatch
from gasswarm.bridge.gcs.relay import GcsRelay
from gasswarm.bridge.guidance import GuidanceLoop, Leg
from gasswarm.bridge.link.loop_thread import LoopThread
from gasswarm.bridge.link.vehicle_link import LinkError, TakenOver
from gasswarm.bridge.link_supervision import LinkSupervisor
from gasswarm.bridge.mission import BEFORE_FLIGHT, HANDED_OVER, Phase
from gasswarm.bridge.outputs.flight_log import FlightLog
from gasswarm.bridge.outputs.live_view import watch
from gasswarm.bridge.outputs.trajectory_plot import plot_trajectories
from gasswarm.bridge.swarm_picture import SwarmPicture
from gasswarm.bridge.vehicle_run import VehicleRun
from gasswarm.config import ScenarioConfig
from gasswarm.mavlink.flavours import flying_modes
from gasswarm.controllers.fly_home import FlyHome
from gasswarm.core.clock import ScaledClock
from gasswarm.core.path_metrics import ARRIVAL_RADIUS_M
from gasswarm.autopilots.mock.process import MockAutopilotProcess

POSITION_AFTER_S = 3.0  # vehicle seconds for the first position after disarming (10 Hz), and landed_state (1 Hz)


class SwarmRunner:
    def __init__(self, cfg: ScenarioConfig, out_dir: Path | None = None, live: bool = True,
                 log: Callable[[str], None] | None = None) -> None:
        self.cfg = cfg
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.run_dir = Path(out_dir or cfg.output.dir) / f"{cfg.name}-{stamp}"
        self.live = live
        self.clock = ScaledClock(cfg.autopilot.speedup)
        self.frame = cfg.origin.build()
        self.plume = cfg.build_plume()
        self.abort = threading.Event()
        self.interrupted = False
        self.messages: list[str] = []
        self._log_fn = log or (lambda m: print(m, file=sys.stderr, flush=True))
        self._log_lock = threading.Lock()
        self.runs: list[VehicleRun] = []
        self.tlogs: dict[str, str] = {}  # vehicle name -> its .tlog
        self.gcs: GcsRelay | None = None  # the ground stations beside the bridge (gcs.outputs)
        self.mock_stats: dict | None = None
        self.mock_process: MockAutopilotProcess | None = None  # while a run has one
        self.picture = SwarmPicture(self.runs)  # where every vehicle is, for every control loop
        self.supervisor = LinkSupervisor(cfg.flight, self.log)
        self.guidance = GuidanceLoop(cfg.flight, self.clock, self.supervisor, self.picture, self.runs, self.abort,
                                     self.log)
        self.io: LoopThread | None = None  # every link's I/O, while a run has links
        self.control: LoopThread | None = None  # every vehicle's controlled flights
        self.control_watch: ControlWatch | None = None

    def log(self, text: str) -> None:
        # every vehicle's thread and both loops log: one line at a time (print() writes the text
        # and its newline separately, so two at once came out on one line)
        with self._log_lock:
            self.messages.append(text)
            if not self.live:
                self._log_fn(text)

    # ------------------------------------------------------------------ setup
    def _build_runs(self, autopilots) -> None:
        cfg = self.cfg
        conns = wiring.connections(cfg, autopilots)
        self.io = LoopThread(f"{cfg.name}-io", log=self.log)
        self.control = LoopThread(f"{cfg.name}-control", log=self.log)
        self.control_watch = ControlWatch(self.control, self.clock, cfg.flight.control_stall_s, self.runs)
        if cfg.gcs.outputs:
            self.gcs = GcsRelay(wiring.relay_settings(cfg), log=self.log)
            self.gcs.open()
        for run, tlog in wiring.vehicle_runs(cfg, conns, self.frame, self.clock, self.plume, self.run_dir, self.io,
                                             self.gcs, self.log):
            self.runs.append(run)  # at once: the list the picture, the guidance loop and the close hold
            if tlog is not None:
                self.tlogs[run.name] = tlog

    # ------------------------------------------------------------------ flight
    def run(self) -> dict:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "config.json").write_text(self.cfg.model_dump_json(indent=2))
        log_path = self.run_dir / f"flight_log.{self.cfg.output.log_format}"
        self.guidance.flight_log = FlightLog(log_path, self.cfg.output.log_format)
        threads: list[threading.Thread] = []
        autopilots = None
        try:
            autopilots = wiring.autopilots_for(self.cfg, self.run_dir, self.frame)
            if isinstance(autopilots, MockAutopilotProcess):
                self.mock_process = autopilots
            self._build_runs(autopilots)
            self.t0 = self.guidance.t0 = self.clock.now()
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
            self.guidance.flight_log.close()
            if autopilots is not None:
                autopilots.stop()
                self.mock_stats = getattr(autopilots, "stats", None)
        return self._finish(log_path)

    def _watch(self, threads: list[threading.Thread]) -> None:
        """Until every vehicle's thread has ended (the live view meanwhile)."""
        watch(threads, self.runs, self.messages, lambda: self.clock.now() - self.t0, self.live)

    def _fly(self, r: VehicleRun) -> None:
        """One vehicle, start to finish. Never raises: errors are recorded and the vehicle landed."""
        try:
            r.phase = Phase.CONNECTING
            r.link.connect()
            if not self.abort.is_set():
                r.phase = Phase.TAKE_OFF
                r.link.prepare_flight(self.cfg.flight.altitude_m, ready=lambda: self._peers_heard(r))
                climbed = r.link.state()  # straight up from the launch spot
                r.launch_ne_m = None if climbed is None else climbed.pos_ne_m.copy()
            if not self.abort.is_set():
                r.phase = Phase.SEEKING
                self.control_watch.run(r, self._seek(r))
            else:
                r.outcome = "aborted"
            if r.outcome in HANDED_OVER:  # the autopilot (or its pilot) has it: don't fight it
                self._hand_over(r, r.link.mode)
                return
            r.link.command_velocity(np.zeros(3))
            if r.at_source:  # the other drones' bridges queue behind it
                r.link.announce_seek(r.outcome)
            if r.outcome == "link_lost":
                r.phase = Phase.LOST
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
                        self._hand_over(r, r.link.mode)
                        return
                r.phase = Phase.RETURNING if action == "rtl" else Phase.LANDING
                self._send_away(r, action)
                r.link.wait_disarmed()
                self._wait_position_after(r, self.clock.now())
            r.last_state = r.link.state() or r.last_state
            r.phase = Phase.LANDED
        except TakenOver as e:  # a pilot's (or failsafe's) mode while the bridge asked for one: theirs
            self.log(f"{e}: giving it control")
            r.outcome = r.outcome or e.outcome
            self._hand_over(r, e.mode)
        except LinkError as e:
            r.error = str(e)
            r.phase = Phase.FAILED
            self.log(f"{r.name}: {e}")
            self._safe_state(r)
        except Exception as e:  # a bug must still leave the vehicle safe
            r.error = f"{type(e).__name__}: {e}"
            r.phase = Phase.FAILED
            self.log(f"{r.name}: internal error: {r.error}")
            self._safe_state(r)

    @staticmethod
    def _hand_over(r: VehicleRun, mode: str) -> None:
        """The autopilot, or its pilot, has the vehicle (in `mode`): no more setpoints, and no
        finder at the source for the others to queue behind."""
        r.link.stop_setpoints()
        r.handed_over = mode
        if r.at_source:  # flown elsewhere now (a finder on its way home too)
            r.at_source = False
            r.link.announce_seek("")
        r.last_state = r.link.state() or r.last_state
        r.phase = Phase.HANDED_OVER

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
        r.phase = Phase.HOVERING
        while not self.abort.is_set() and any(o.phase in (*BEFORE_FLIGHT, Phase.SEEKING)
                                               for o in self.runs):
            link, f = r.link, r.link.flavour
            # a pilot's mode, or the autopilot's own LAND or RTL: theirs (PX4's offboard-loss HOLD
            # is landed by the bridge when the others are done)
            if link.armed and link.mode not in flying_modes(f):
                raise TakenOver.of(r.name, f, link.mode, "while hovering at the source")
            link.command_velocity(np.zeros(3))  # hold; the others keep their distance from it
            self.clock.sleep(0.2)
        return "land" if not self.abort.is_set() else self.cfg.safety.safe_action

    def _return_home(self, r: VehicleRun) -> str | None:
        """on_source rtl, flown by the bridge: FlyHome through the guidance loop (the safety
        envelope, the others' separation), then 'land' there. The autopilot's own RTL knows
        nothing of the swarm. Returns the action that follows ('land'; the safe action if the
        flight home failed), or None: handed over."""
        if r.launch_ne_m is None:
            r.returned = "no_home"
            return self.cfg.safety.safe_action
        f = self.cfg.flight
        home = Leg("on the way home", FlyHome(r.launch_ne_m, f.return_speed_mps, f.altitude_gain_per_s), seeking=False)
        r.phase = Phase.RETURNING
        r.link.announce_seek("")  # no longer at the source: a peer passing by, not one to queue behind
        try:
            r.returned = self.control_watch.run(r, self.guidance.fly(r, home))
        except ControlStalled:
            r.returned = "stalled"
            raise
        except BaseException:
            r.returned = "failed"
            raise
        self.log(f"{r.name}: return {'home' if r.returned == 'home' else 'ended: ' + r.returned}")
        if r.returned in HANDED_OVER:
            return None
        return "land" if r.returned == "home" else self.cfg.safety.safe_action

    def _wait_position_after(self, r: VehicleRun, since_s: float, timeout_s: float = POSITION_AFTER_S) -> None:
        """Until a position received after `since_s`, and the land detector's on-ground where it
        reports one (bounded): the disarming HEARTBEAT can come before the position of the
        touchdown (a mock or SITL that fell behind sends both in one burst), and the one before it
        is still in the air (a loaded CI run: landed false); landed_state comes at 1 Hz."""
        deadline = self.clock.now() + timeout_s
        while self.clock.now() < deadline:
            s = r.link.state()
            if s is not None and s.time_s > since_s and s.on_ground is not False:
                return
            self.clock.sleep(0.05)

    def _safe_state(self, r: VehicleRun) -> None:
        try:
            state = r.link.state()
            if state is not None and state.armed:
                r.link.command_velocity(np.zeros(3))
                self._send_away(r, self.cfg.safety.safe_action)
                self.log(f"{r.name}: commanded to {self.cfg.safety.safe_action}")
        except TakenOver as e:  # armed in a pilot's (or failsafe's) mode: not ours to land
            r.handed_over = e.mode
            self.log(f"{e}: no safe state commanded over it")
        except Exception as e:  # noqa: BLE001 - the link may be the thing that failed
            self.log(f"{r.name}: could not command a safe state: {e}")

    @staticmethod
    def _send_away(r: VehicleRun, action: str) -> None:
        """LAND where it is, or RTL; without waiting for the touchdown."""
        if action == "rtl":
            r.link.return_to_launch()
        else:
            r.link.land(wait=False)

    async def _seek(self, r: VehicleRun) -> None:
        """The seek phase of one vehicle, on the control loop: its controller through the
        guidance loop until it is done, the time is up, or the link is lost."""
        outcome = await self.guidance.fly(r, Leg("of the seek", r.controller, seeking=True))
        # a flight given up (a hung controller) ends as its vehicle's thread said: the loop, back
        # after it landed and the run ended, found the abort and said 'aborted' (a loaded run)
        if not r.abandoned:
            r.outcome = outcome

    # ------------------------------------------------------------------ results
    def _finish(self, log_path: Path) -> dict:
        tracks = {r.name: np.array(r.track).reshape(-1, 2) for r in self.runs}
        site = self.cfg.site.build()  # the site's walls: drawn, and what the shortest way goes round
        walls = None if site is None else site.as_array()
        plot_path = None
        if any(len(t) for t in tracks.values()):
            plot_path = plot_trajectories(self.run_dir / "trajectories.png", self.plume, tracks,
                                          self.cfg.flight.altitude_m, f"{self.cfg.name}: {self.cfg.controller.kind}",
                                          walls)
        vehicles = [r.summary(self.plume.source_ne_m, walls) for r in self.runs]
        summary = {"scenario": self.cfg.name, "run_dir": str(self.run_dir), "flight_log": str(log_path),
                   "log_lines": self.guidance.flight_log.lines, "plot": str(plot_path) if plot_path else None,
                   "tlogs": self.tlogs,
                   "source_ne_m": [float(x) for x in self.plume.source_ne_m],
                   "vehicles": vehicles, "search_score": search_score(vehicles),
                   "final_separation_m": self.picture.final_separation(),
                   # the slowest 5 s of the control loop: ticks a second per vehicle flown (None: none judged)
                   "control_rate_hz": {"asked": self.cfg.flight.control_rate_hz,
                                       "worst": None if (w := self.guidance.control_rate.worst_hz) is None
                                       else round(w, 2)},
                   "gcs": self.gcs.stats() if self.gcs is not None else None,
                   "autopilot": self.mock_stats}
        (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary


def search_score(vehicles: list[dict]) -> dict | None:
    """The run scored as `gasswarm experiment turbulent` scores a simulated one: success is a
    vehicle within ARRIVAL_RADIUS_M of the true source; the time and path efficiency are those of
    the first vehicle there (VehicleRun.arrival). None: no vehicle came that close."""
    came = [v for v in vehicles if v["arrival"] is not None]
    if not came:
        return None
    first = min(came, key=lambda v: v["arrival"]["run_time_s"])
    return {"vehicle": first["vehicle"], "radius_m": ARRIVAL_RADIUS_M, **first["arrival"]}

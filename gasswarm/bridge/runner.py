"""SwarmRunner: flies every vehicle of a scenario, one decentralised control loop each.

Each vehicle's loop sees only its own sensors and its own telemetry (as in the paper); the
runner only starts them, watches them, and collects the log, the plot and the summary. Any
failure or interruption puts every vehicle still flying into a safe state (stop, then land).
"""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from gasswarm.bridge.can_array import CanSensorArray
from gasswarm.bridge.flight_log import FlightLog
from gasswarm.bridge.mavlink_vehicle import LinkSettings, MavlinkVehicle
from gasswarm.bridge.sensor_array import SensorArray
from gasswarm.bridge.simulated_array import SimulatedSensorArray
from gasswarm.bridge.trajectory_plot import plot_trajectories
from gasswarm.bridge.vehicle_link import LinkError
from gasswarm.bridge.vehicle_state import VehicleState
from gasswarm.clock import ScaledClock
from gasswarm.config import ScenarioConfig
from gasswarm.controllers.base import Controller
from gasswarm.sim.mock_process import MockAutopilotProcess


@dataclass
class VehicleRun:
    """One vehicle's flight: its parts and what the live view and summary report."""

    name: str
    link: MavlinkVehicle
    array: SensorArray
    controller: Controller
    phase: str = "waiting"
    outcome: str = ""
    error: str = ""
    last_state: VehicleState | None = None
    last_level: float | None = None
    last_reason: str = ""
    path_length_m: float = 0.0
    seek_time_s: float = 0.0
    holding: bool = False
    track: list = field(default_factory=list)

    def summary(self, source_ne_m: np.ndarray) -> dict:
        s = self.last_state
        dist = None if s is None else float(np.linalg.norm(s.pos_ne_m - source_ne_m))
        return {"vehicle": self.name, "outcome": self.outcome or ("error" if self.error else "unfinished"),
                "final_distance_m": None if dist is None else round(dist, 3),
                "path_length_m": round(self.path_length_m, 3), "time_s": round(self.seek_time_s, 2),
                "final_position_ne_m": None if s is None else [round(float(x), 3) for x in s.pos_ne_m],
                "final_sensor_mean": None if self.last_level is None else round(self.last_level, 4),
                "landed": s is not None and not s.armed and s.alt_rel_m < 0.3,
                "sensor_counters": getattr(self.array, "counters", None),
                "error": self.error or None}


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
        self.runs: list[VehicleRun] = []
        self.flight_log: FlightLog | None = None
        self.t0 = 0.0

    def log(self, text: str) -> None:
        self.messages.append(text)
        if not self.live:
            self._log_fn(text)

    # ------------------------------------------------------------------ setup
    def _connections(self, mock: MockAutopilotProcess | None) -> list[tuple[str, int]]:
        if mock is None:
            return [(v.connection, v.sysid) for v in self.cfg.vehicles]
        ports = mock.start()
        return [(p["connection"], p["sysid"]) for p in ports]

    def _mock(self) -> MockAutopilotProcess | None:
        ap = self.cfg.autopilot
        if ap.kind != "mock":
            return None
        return MockAutopilotProcess(len(self.cfg.vehicles), ap.flavour, ap.speedup,
                                    [v.start_ne_m for v in self.cfg.vehicles], [v.sysid for v in self.cfg.vehicles],
                                    self.frame, ap.ekf_ready_s, ap.transport, ap.base_port)

    def _build_runs(self, connections: list[tuple[str, int]]) -> None:
        cfg = self.cfg
        geometry = cfg.sensors.build_geometry()
        settings = LinkSettings(setpoint_rate_hz=cfg.flight.setpoint_rate_hz)
        seeds = np.random.SeedSequence(cfg.seed).spawn(len(cfg.vehicles))
        for vcfg, (conn, sysid), seed in zip(cfg.vehicles, connections, seeds):
            link = MavlinkVehicle(vcfg.name, conn, sysid, self.frame, self.clock, settings, log=self.log)
            self.runs.append(VehicleRun(vcfg.name, link, self._sensor_array(vcfg, geometry, seed),
                                        cfg.controller.build(geometry)))

    def _sensor_array(self, vcfg, geometry, seed) -> SensorArray:
        sens = self.cfg.sensors
        if sens.kind == "can":
            return CanSensorArray(sens.bus.kwargs(vcfg.can_channel), sens.protocol(vcfg.can_node_id),
                                  [s.build() for s in sens.sensors], self.clock, sens.stale_s, sens.stuck_s,
                                  sens.board_timeout_s, log=self.log, name=f"{vcfg.name} sensors")
        dynamics = sens.dynamics.build() if sens.dynamics else None
        return SimulatedSensorArray(geometry, self.plume, sens.noise_sigma, np.random.default_rng(seed), dynamics)

    # ------------------------------------------------------------------ flight
    def run(self) -> dict:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "config.json").write_text(self.cfg.model_dump_json(indent=2))
        log_path = self.run_dir / f"flight_log.{self.cfg.output.log_format}"
        self.flight_log = FlightLog(log_path, self.cfg.output.log_format)
        mock = self._mock()
        threads: list[threading.Thread] = []
        try:
            self._build_runs(self._connections(mock))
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
            for r in self.runs:
                r.link.close()
                r.array.close()
            self.flight_log.close()
            if mock is not None:
                mock.stop()
        return self._finish(log_path)

    def _watch(self, threads: list[threading.Thread]) -> None:
        if not self.live:
            while any(t.is_alive() for t in threads):
                time.sleep(0.1)
            return
        from rich.console import Console
        from rich.live import Live

        from gasswarm.bridge.live_view import render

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
                r.link.prepare_flight(self.cfg.flight.altitude_m)
            if not self.abort.is_set():
                r.phase = "seeking"
                self._control_loop(r)
            else:
                r.outcome = "aborted"
            r.phase = "landing"
            r.link.command_velocity(np.zeros(3))
            if r.link.armed:
                r.link.land(wait=True)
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

    def _safe_state(self, r: VehicleRun) -> None:
        try:
            state = r.link.state()
            if state is not None and state.armed:
                r.link.command_velocity(np.zeros(3))
                r.link.land(wait=False)
                self.log(f"{r.name}: commanded to land")
        except Exception as e:  # noqa: BLE001 - the link may be the thing that failed
            self.log(f"{r.name}: could not command a safe state: {e}")

    def _control_loop(self, r: VehicleRun) -> None:
        f = self.cfg.flight
        period = 1.0 / f.control_rate_hz
        # on-demand arrays (simulated) have no frame events: they run on the timer
        sensor_triggered = f.control_trigger == "sensor" and r.array.supports_frame_events
        start = self.clock.now()
        next_tick = start
        prev = None
        while True:
            now = self.clock.now()
            if self.abort.is_set():
                r.outcome = "aborted"
                return
            if now - start > f.max_flight_time_s:
                r.outcome = "timeout"
                self.log(f"{r.name}: no result within max_flight_time_s = {f.max_flight_time_s:g} s")
                return
            state = r.link.state()
            frame = r.array.read(state, now)
            cmd = r.controller.decide(frame, state)
            climb = np.clip(f.altitude_gain_per_s * (f.altitude_m - state.alt_rel_m), -f.max_climb_mps, f.max_climb_mps)
            vel = np.array([0.0, 0.0, -climb]) if cmd.hold else np.array([*cmd.vel_ne_mps, -climb])
            r.link.command_velocity(vel, send_now=sensor_triggered)
            if cmd.hold != r.holding:  # tell the operator why it stopped, and when it goes on
                r.holding = cmd.hold
                if not cmd.done:
                    self.log(f"{r.name}: {'holding: ' + cmd.reason if cmd.hold else 'resuming: ' + cmd.reason}")
            if prev is not None:
                r.path_length_m += float(np.linalg.norm(state.pos_ne_m - prev))
            prev = state.pos_ne_m
            r.track.append(state.pos_ne_m)
            r.last_state, r.last_level, r.last_reason = state, frame.mean_valid(), cmd.reason
            r.seek_time_s = now - start
            self.flight_log.write(self._record(r.name, now, state, frame, vel, cmd))
            if cmd.done:
                r.outcome = cmd.outcome
                self.log(f"{r.name}: {cmd.reason} after {r.seek_time_s:.1f} s, {r.path_length_m:.1f} m flown")
                return
            next_tick += period
            if sensor_triggered:  # act on each complete sensor frame, at least at the control rate
                r.array.wait_new_frame(max(next_tick - self.clock.now(), 0.0))
                next_tick = max(next_tick, self.clock.now())
            else:
                self.clock.sleep(next_tick - self.clock.now())

    def _record(self, name, now, state, frame, vel, cmd) -> dict:
        return {"t_s": round(now - self.t0, 3), "vehicle": name, "boot_s": state.boot_time_s,
                "pos_n_m": round(float(state.pos_ned_m[0]), 3), "pos_e_m": round(float(state.pos_ned_m[1]), 3),
                "pos_d_m": round(float(state.pos_ned_m[2]), 3), "alt_rel_m": round(state.alt_rel_m, 3),
                "vel_n_mps": float(state.vel_ned_mps[0]), "vel_e_mps": float(state.vel_ned_mps[1]),
                "vel_d_mps": float(state.vel_ned_mps[2]), "yaw_rad": round(state.yaw_rad, 4), "mode": state.mode,
                "armed": state.armed, "values": [round(float(v), 5) for v in frame.values],
                "valid": [bool(v) for v in frame.valid], "cmd_vn_mps": round(float(vel[0]), 4),
                "cmd_ve_mps": round(float(vel[1]), 4), "cmd_vd_mps": round(float(vel[2]), 4),
                "hold": cmd.hold, "reason": cmd.reason}

    # ------------------------------------------------------------------ results
    def _finish(self, log_path: Path) -> dict:
        tracks = {r.name: np.array(r.track).reshape(-1, 2) for r in self.runs}
        plot_path = None
        if any(len(t) for t in tracks.values()):
            plot_path = plot_trajectories(self.run_dir / "trajectories.png", self.plume, tracks,
                                          self.cfg.flight.altitude_m, f"{self.cfg.name}: {self.cfg.controller.kind}")
        summary = {"scenario": self.cfg.name, "run_dir": str(self.run_dir), "flight_log": str(log_path),
                   "log_lines": self.flight_log.lines, "plot": str(plot_path) if plot_path else None,
                   "source_ne_m": [float(x) for x in self.plume.source_ne_m],
                   "vehicles": [r.summary(self.plume.source_ne_m) for r in self.runs]}
        (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary

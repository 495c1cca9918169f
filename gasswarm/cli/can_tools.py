"""`gasswarm can-bench` and `gasswarm can-sim`: the CAN sensor array on the bench, and an
emulated array board flying with a (mock or SITL) vehicle."""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
from pathlib import Path

import can
import numpy as np

from gasswarm.sensors.can_array import CanSensorArray
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.core.clock import ScaledClock
from gasswarm.config import ConfigError, ScenarioConfig

ARROWS = "↑↗→↘↓↙←↖"  # north-up, clockwise


def heading_arrow(vel_ne) -> str:
    if vel_ne is None or not np.any(vel_ne):
        return "· hold"
    bearing = math.degrees(math.atan2(vel_ne[1], vel_ne[0])) % 360
    return f"{ARROWS[int((bearing + 22.5) // 45) % 8]} {bearing:5.1f}°"


def _can_sensors(cfg: ScenarioConfig, what: str):
    if cfg.sensors.kind != "can":
        raise ConfigError(f"{what} needs `sensors: {{kind: can, ...}}` in the config, not {cfg.sensors.kind!r}")
    return cfg.sensors


def bench(cfg: ScenarioConfig, record: Path | None, duration_s: float | None, live: bool, as_json: bool) -> int:
    """Show every sensor of the first vehicle's array live, and the heading the controller would fly."""
    sens = _can_sensors(cfg, "can-bench")
    vehicle = cfg.vehicles[0]
    clock = ScaledClock(1.0)  # the bench is real hardware in real time
    recorder = can.Logger(str(record)) if record else None  # .asc, .blf, .log, ... by extension
    messages: list[str] = []
    array = CanSensorArray(sens.bus.kwargs(vehicle.can_channel), sens.protocol(vehicle.can_node_id),
                           [s.build() for s in sens.sensors], clock, sens.stale_s, sens.stuck_s,
                           sens.board_timeout_s, recorder, log=messages.append, name="bench")
    controller = cfg.controller.build(sens.build_geometry())
    state = VehicleState(0.0, np.zeros(3), np.zeros(3), 0.0, 0.0, False, "BENCH")
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    headings = 0
    last = {}
    try:
        from rich.console import Console
        from rich.live import Live

        console = Console(stderr=True)
        live_ctx = Live(console=console, refresh_per_second=4) if live else None
        if live_ctx:
            live_ctx.start()
        end = None if duration_s is None else clock.now() + duration_s
        shown = 0
        while not stop.is_set() and (end is None or clock.now() < end):
            array.wait_new_frame(0.25)
            frame = array.read(state, clock.now())
            cmd = controller.decide(frame, state)
            headings += 1
            last = {"frame": frame, "cmd": cmd, "snapshot": array.last_snapshot}
            if live_ctx:
                live_ctx.update(_bench_table(array, frame, cmd))
                for m in messages[shown:]:
                    live_ctx.console.print(m)
                shown = len(messages)
        if live_ctx:
            live_ctx.stop()
    except KeyboardInterrupt:
        pass
    finally:
        array.close()
    snap = last.get("snapshot")
    result = {"headings": headings, "counters": array.counters,
              "sensors": [] if snap is None else [
                  {"index": s.index, "raw": None if math.isnan(r) else r, "valid": bool(v), "reason": why,
                   "rate_hz": round(float(rate), 2), "age_s": None if math.isinf(a) else round(float(a), 4)}
                  for s, r, v, why, rate, a in zip(array.specs, snap.raw, snap.valid, snap.reasons, snap.rate_hz,
                                                    snap.age_s)],
              "heading": None if not last else heading_arrow(last["cmd"].vel_ne_mps if not last["cmd"].hold else None),
              "record": str(record) if record else None, "messages": messages}
    if as_json:
        print(json.dumps(result, indent=2))
    elif not live:
        print(json.dumps(result["counters"]))
        for s in result["sensors"]:
            print(s)
        print("heading:", result["heading"])
    return 0


def _bench_table(array: CanSensorArray, frame, cmd):
    from rich.table import Table

    snap = array.last_snapshot
    table = Table(title=f"gas sensor array  heading: {heading_arrow(None if cmd.hold else cmd.vel_ne_mps)}"
                        f"  ({cmd.reason})")
    for col in ("sensor", "raw", "value", "rate Hz", "age ms", "state"):
        table.add_column(col, justify="right" if col not in ("state",) else "left")
    for k, spec in enumerate(array.specs):
        age = snap.age_s[k]
        table.add_row(str(spec.index), "-" if math.isnan(snap.raw[k]) else f"{snap.raw[k]:.0f}",
                      "-" if math.isnan(frame.values[k]) else f"{frame.values[k]:.2f}", f"{snap.rate_hz[k]:.1f}",
                      "-" if math.isinf(age) else f"{age * 1e3:.0f}", snap.reasons[k] or "ok",
                      style="" if snap.valid[k] else "red")
    errors = {k: v for k, v in snap.counters.items() if v and k not in ("frames", "measurements", "status_frames")}
    table.caption = f"frames {snap.counters['frames']}  " + "  ".join(f"{k} {v}" for k, v in errors.items())
    return table


def simulate(cfg: ScenarioConfig, dropouts, duration_s: float | None) -> int:
    """One emulated board per vehicle, each sampling the plume at its vehicle's telemetry."""
    from gasswarm.bridge.link.mavlink_vehicle import LinkSettings, MavlinkVehicle
    from gasswarm.emulators.can_board import EmulatedGasBoard

    sens = _can_sensors(cfg, "can-sim")
    if cfg.autopilot.kind != "external":
        raise ConfigError("can-sim flies with vehicles someone else started: it needs `autopilot: {kind: external}` "
                          "with each vehicle's connection")
    clock = ScaledClock(cfg.autopilot.speedup)
    plume = cfg.build_plume()
    frame = cfg.origin.build()
    say = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    links, boards, buses = [], [], []
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        for i, v in enumerate(cfg.vehicles):
            # a listener: its own GCS sysid, so the autopilot sees the flying bridge as sysid 255
            link = MavlinkVehicle(f"{v.name} telemetry", v.connection, v.sysid, frame, clock,
                                  LinkSettings(gcs_sysid=254), log=say)
            link.connect()
            link.request_streams()
            links.append(link)
            bus = can.Bus(**sens.bus.kwargs(v.can_channel))
            buses.append(bus)
            board = EmulatedGasBoard(bus, sens.protocol(v.can_node_id), [s.build() for s in sens.sensors], plume,
                                     link.state, clock, sens.rate_hz, sens.noise_sigma,
                                     np.random.default_rng(cfg.seed + i), dropouts)
            boards.append(board.start())
        print("READY " + json.dumps({"boards": [b.protocol.node_id for b in boards]}), flush=True)
        end = None if duration_s is None else time.monotonic() + duration_s
        while not stop.is_set() and (end is None or time.monotonic() < end):
            stop.wait(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        for b in boards:
            b.stop()
        for link in links:
            link.close()
        time.sleep(0.1)
        for bus in buses:
            bus.shutdown()
    return 0

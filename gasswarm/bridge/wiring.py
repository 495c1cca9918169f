"""Wiring: a scenario's config made into what the runner flies.

What the vehicles fly on (the mock in its own process, SITL instances, or external autopilots),
and per vehicle its link (signing, peers, the setpoint stream's bounds, its tlog, the GCS relay),
its sensor array (simulated from the plume, or read over CAN), its controller and its safety
envelope. Config flows one way: the validated model in, constructed parts out.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from gasswarm.autopilots.mock.process import MockAutopilotProcess
from gasswarm.bridge.gcs.relay import GcsRelay, RelaySettings
from gasswarm.bridge.link.loop_thread import LoopThread
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.settings import GCS_COMPONENT, LinkSettings, PeerPolicy, per_drone_component
from gasswarm.bridge.safety_envelope import SafetyEnvelope
from gasswarm.sensors.sensor_array import SensorArray
from gasswarm.bridge.vehicle_run import VehicleRun
from gasswarm.config import ScenarioConfig
from gasswarm.config.sensors import ArrayContext
from gasswarm.controllers.plugin_guard import guard_of
from gasswarm.core.clock import ScaledClock
from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.tlog import TlogWriter


def autopilots_for(cfg: ScenarioConfig, run_dir: Path, frame: LocalFrame):
    """What the runner starts for the vehicles to fly on: SITL instances, the mock, or None
    (external autopilots). Anything returned has start() -> connections, and stop()."""
    ap = cfg.autopilot
    if ap.kind == "sitl":
        return cfg.sitl_swarm(run_dir / "sitl")
    if ap.kind != "mock":
        return None
    keys = {v.sysid: v.signing.key() for v in cfg.vehicles if v.signing is not None}
    return MockAutopilotProcess(ap.options(), [v.start_ne_m for v in cfg.vehicles], [v.sysid for v in cfg.vehicles],
                                frame, keys)


def connections(cfg: ScenarioConfig, autopilots) -> list[tuple[str, int]]:
    """(connection string, sysid) per vehicle: the started autopilots', or the config's."""
    if autopilots is None:
        return [(v.connection, v.sysid) for v in cfg.vehicles]
    return [(p["connection"], p["sysid"]) for p in autopilots.start()]


def relay_settings(cfg: ScenarioConfig) -> RelaySettings:
    g = cfg.gcs
    signed = g.resolved_auth(any(v.signing is not None for v in cfg.vehicles)) == "signed"
    return RelaySettings(tuple(g.outputs), g.signing.key() if signed else None, tuple(g.allow_from),
                         tuple(g.forward), g.max_clients, g.client_timeout_s, g.rate_hz,
                         frozenset(v.sysid for v in cfg.vehicles) | frozenset(p.sysid for p in cfg.peers))


def sensor_array(cfg: ScenarioConfig, vcfg, geometry, plume, seed, clock: ScaledClock,
                 log: Callable[[str], None]) -> SensorArray:
    """The vehicle's array, as its kind builds it (simulated, CAN, a plugin's board)."""
    return cfg.sensors.build_array(ArrayContext(vcfg, geometry, plume, np.random.default_rng(seed), clock, log))


def vehicle_runs(cfg: ScenarioConfig, conns: list[tuple[str, int]], frame: LocalFrame, clock: ScaledClock, plume,
                 run_dir: Path, io_loop: LoopThread, gcs: GcsRelay | None,
                 log: Callable[[str], None]) -> Iterator[tuple[VehicleRun, str | None]]:
    """Every vehicle's parts, one vehicle at a time, with the tlog its link writes: the caller
    keeps each as it comes, so what was built before a vehicle that fails is closed too."""
    geometry = cfg.sensors.build_geometry()
    seeds = np.random.SeedSequence(cfg.seed).spawn(len(cfg.vehicles))
    limits = cfg.build_limits()
    peers = PeerPolicy(frozenset(p.sysid for p in cfg.peers),
                       {p.sysid: p.signing.key() for p in cfg.peers if p.signing is not None},
                       speed_bound_mps=cfg.safety.max_speed_mps)
    for vcfg, (conn, sysid), seed in zip(cfg.vehicles, conns, seeds):
        controller = cfg.controller.build(geometry)  # first: it opens nothing
        guard = guard_of(controller)
        if guard is not None:  # a plugin's (under a stopping rule too): its slow decisions are logged
            guard.log = log
        settings = LinkSettings(setpoint_rate_hz=cfg.flight.setpoint_rate_hz,
                                velocity_bias_tau_s=cfg.flight.velocity_bias_tau_s,
                                signing_key=vcfg.signing.key() if vcfg.signing else None, peers=peers,
                                max_speed_mps=cfg.safety.max_speed_mps, max_climb_mps=cfg.safety.max_climb_mps,
                                gcs_compid=per_drone_component(sysid) if cfg.peers else GCS_COMPONENT)
        tlog = TlogWriter(run_dir / f"{vcfg.name}.tlog") if cfg.output.tlog else None
        link = MavlinkVehicle(vcfg.name, conn, sysid, frame, clock, settings, log=log, io_loop=io_loop, tlog=tlog,
                              forward=gcs.from_vehicle if gcs else None)
        if gcs is not None:
            gcs.attach(sysid, link)
        try:
            array = sensor_array(cfg, vcfg, geometry, plume, seed, clock, log)
        except BaseException:
            link.close()
            raise
        yield (VehicleRun(vcfg.name, link, array, controller, envelope=SafetyEnvelope(limits, sysid)),
               None if tlog is None else str(tlog.path))

"""A whole scenario: the top of the config tree, and its cross-field checks."""

from __future__ import annotations

from typing import Annotated, Literal, Union

import numpy as np
from pydantic import Field, model_validator

from gasswarm.config.autopilot import ExternalAutopilotConfig, MockAutopilotConfig, SitlAutopilotConfig
from gasswarm.config.base import Strict
from gasswarm.config.controller_registry import DEFAULT as DEFAULT_CONTROLLER, ControllerConfig
from gasswarm.config.flight import FlightConfig
from gasswarm.config.gcs import GcsConfig
from gasswarm.config.plumes import GaussianPlumeConfig, PuffPlumeConfig, SqrtPlumeConfig
from gasswarm.config.safety import SafetyConfig
from gasswarm.config.sensor_registry import DEFAULT as DEFAULT_SENSORS, SensorsConfig
from gasswarm.config.site import SiteConfig
from gasswarm.config.vehicle import PeerConfig, VehicleConfig
from gasswarm.controllers.swarm_belief import STANDOFF_PAST_KEEP_M
from gasswarm.core.local_frame import LocalFrame


class OriginConfig(Strict):
    """Geodetic origin of the swarm's shared NED frame."""

    lat_deg: float = Field(ge=-90, le=90)
    lon_deg: float = Field(ge=-180, le=180)
    alt_amsl_m: float = 0.0

    def build(self) -> LocalFrame:
        return LocalFrame(self.lat_deg, self.lon_deg, self.alt_amsl_m)


class OutputConfig(Strict):
    dir: str = "runs"
    log_format: Literal["jsonl", "csv"] = "jsonl"
    tlog: bool = Field(True, description="write <vehicle>.tlog per vehicle in the run directory: every MAVLink "
                                         "message in and out, as MAVProxy logs them")


class ScenarioConfig(Strict):
    name: str = "scenario"
    seed: int = 0
    origin: OriginConfig
    plume: Annotated[Union[GaussianPlumeConfig, SqrtPlumeConfig, PuffPlumeConfig], Field(discriminator="kind")]
    sensors: SensorsConfig = DEFAULT_SENSORS  # simulated, can, or a plugin's board (sensor_registry.py)
    controller: ControllerConfig = DEFAULT_CONTROLLER  # any registered kind, or a plugin (controller_registry.py)
    autopilot: Annotated[Union[MockAutopilotConfig, SitlAutopilotConfig, ExternalAutopilotConfig],
                         Field(discriminator="kind")]
    vehicles: list[VehicleConfig] = Field(min_length=1)
    # the swarm's vehicles other bridges fly (`gasswarm fly --vehicle` lists the others here)
    peers: list[PeerConfig] = Field(default_factory=list)
    flight: FlightConfig = FlightConfig()
    safety: SafetyConfig = SafetyConfig()
    site: SiteConfig = SiteConfig()  # the site map: walls the envelope keeps the vehicles off
    output: OutputConfig = OutputConfig()
    gcs: GcsConfig = GcsConfig()

    def build_plume(self):
        """The simulated plume, in the site's walls (a puff plume's air goes round them)."""
        return self.plume.build(self.site.build())

    def build_limits(self):
        """The safety envelope's limits, the site's walls among them."""
        return self.safety.build(self.site.build())

    def sitl_swarm(self, log_dir):
        """The SITL instances of `autopilot: {kind: sitl}`, one per vehicle at the geodetic point of
        its start_ne_m, console logs in log_dir (started by the caller)."""
        frame = self.origin.build()
        return self.autopilot.build([v.name for v in self.vehicles], [v.sysid for v in self.vehicles],
                                    [frame.to_geodetic(*v.start_ne_m) for v in self.vehicles], log_dir)

    @model_validator(mode="after")
    def _vehicles_fit_autopilot(self) -> "ScenarioConfig":
        names = [v.name for v in self.vehicles] + [p.name for p in self.peers]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"vehicle names must be unique (vehicles and peers), repeated: {dupes}")
        flown = {v.sysid for v in self.vehicles}
        for i, p in enumerate(self.peers):
            if p.sysid in flown or [q.sysid for q in self.peers].count(p.sysid) > 1:
                raise ValueError(f"peers[{i}] ({p.name}): sysid {p.sysid} is taken by another vehicle or peer; "
                                 "every vehicle of the swarm needs its own")
        signed = [v.name for v in self.vehicles if v.signing is not None]
        unsigned_peers = [p.name for p in self.peers if p.signing is None]
        if signed and unsigned_peers:
            raise ValueError(f"peers {unsigned_peers}: no signing key, while {signed} fly signed: a signed link "
                             "hears only signed peers, so these would never be heard (no separation from them); "
                             "give each its key (its vehicles[].signing)")
        for i, v in enumerate(self.vehicles):
            if self.autopilot.kind == "external" and not v.connection:
                raise ValueError(f"vehicles[{i}] ({v.name}): 'connection' is required with an external "
                                 "autopilot, e.g. tcp:127.0.0.1:5760 or udpin:127.0.0.1:14540")
            if self.autopilot.kind in ("mock", "sitl"):
                what = "the mock autopilot" if self.autopilot.kind == "mock" else "SITL"
                if v.connection:
                    raise ValueError(f"vehicles[{i}] ({v.name}): 'connection' is set by {what}; remove it")
                if v.start_ne_m is None:
                    raise ValueError(f"vehicles[{i}] ({v.name}): 'start_ne_m' (spawn point) is required "
                                     f"with {what}")
                if self.safety.geofence is not None and not self.safety.geofence.build().inside(v.start_ne_m):
                    raise ValueError(f"vehicles[{i}] ({v.name}): start_ne_m {list(v.start_ne_m)} is outside "
                                     "safety.geofence")
        self._starts_apart()
        self._starts_off_walls()
        self._mox_read_once()
        self._standoff_past_separation()
        if self.autopilot.kind == "sitl":
            sysids = [v.sysid for v in self.vehicles]
            if len(set(sysids)) != len(sysids):
                raise ValueError(f"vehicles: sysids must be unique with SITL, got {sysids}")
        self.gcs.check(links_signed=any(v.signing is not None for v in self.vehicles))
        if self.safety.alt_max_m is not None and self.flight.altitude_m > self.safety.alt_max_m:
            raise ValueError(f"flight.altitude_m ({self.flight.altitude_m:g}) is above safety.alt_max_m "
                             f"({self.safety.alt_max_m:g})")
        return self

    def _mox_read_once(self) -> None:
        """sensors.deconvolve hands the controller the exposure; a controller's mox_decay_s then
        takes its fall for a MOX sensor's decay and calls gas that is there no hit."""
        decay = getattr(self.controller, "mox_decay_s", None)
        inverse = getattr(self.sensors, "deconvolve", None)
        if inverse is not None and decay is not None:
            lag = (f" (and set controller.reading_lag_s to the inverse's lag, sensors.deconvolve.window_s / 2 = "
                   f"{inverse.window_s / 2:g} s)" if hasattr(self.controller, "reading_lag_s") else "")
            raise ValueError(f"controller.mox_decay_s ({decay:g}) is for raw MOX readings, and sensors.deconvolve "
                             f"already turns them into the exposure: remove controller.mox_decay_s{lag}")

    def _standoff_past_separation(self) -> None:
        """swarm_belief's waiting vehicles stand where the separation layer would hold the finder
        off the place it must reach to declare the source: too near it, a mistake."""
        standoff = getattr(self.controller, "standoff_m", None)
        if self.controller.kind != "swarm_belief" or standoff is None or not self.safety.min_separation_m:
            return
        keep = self.safety.min_separation_m + self.safety.separation_buffer_m
        least = round(keep + STANDOFF_PAST_KEEP_M, 6)  # 1.1 + 2.2 + 0.5 is 3.8000000000000003
        if standoff < least:
            raise ValueError(f"controller.standoff_m ({standoff:g}) must be at least {least:g} m: the safety layer keeps "
                             f"{keep:g} m between vehicles (safety.min_separation_m {self.safety.min_separation_m:g} + "
                             f"separation_buffer_m {self.safety.separation_buffer_m:g}), so vehicles waiting nearer "
                             f"would hold the finder off the source; set controller.standoff_m to {least:g} or more")

    def _starts_off_walls(self) -> None:
        """A vehicle that starts within safety.wall_clearance_m of a wall is in breach before it
        flies: the site map or the start is wrong. And an abort's RTL is the autopilot's, which
        knows no walls."""
        walls = self.site.build()
        if walls is None:
            return
        if self.safety.safe_action == "rtl":
            raise ValueError("safety.safe_action 'rtl' with site.walls_ne_m: on an abort the autopilot's own RTL flies "
                             "straight home, through any wall of the site map (the bridge's envelope is the only layer "
                             "that knows them); use 'land' (flight.on_source: rtl is flown by the bridge, round them)")
        for i, v in enumerate(self.vehicles):
            if v.start_ne_m is None:
                continue
            d = walls.edges(v.start_ne_m).distance_m
            k = int(np.argmin(d))
            if d[k] < self.safety.wall_clearance_m:
                raise ValueError(f"vehicles[{i}] ({v.name}): start_ne_m {list(v.start_ne_m)} is {d[k]:.2f} m from "
                                 f"site.walls_ne_m[{k}] {list(self.site.walls_ne_m[k])}, inside safety.wall_clearance_m "
                                 f"({self.safety.wall_clearance_m:g} m): start it further off, or correct the map")

    def _starts_apart(self) -> None:
        """Vehicles that start closer than min_separation_m are a mistake: the separation layer
        would push them apart at take-off, into each other's neighbours (40 SITL vehicles on an
        arc 1.4 m apart, min_separation_m 2: 469 violation ticks)."""
        keep = self.safety.min_separation_m
        placed = [v for v in self.vehicles if v.start_ne_m is not None]
        if not keep or len(placed) < 2:
            return
        pos = np.array([v.start_ne_m for v in placed], dtype=float)
        d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        d[np.tril_indices(len(placed))] = np.inf
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[i, j] < keep:
            a, b = placed[i], placed[j]
            raise ValueError(f"vehicles {a.name} and {b.name} start {d[i, j]:.2f} m apart (start_ne_m "
                             f"{list(a.start_ne_m)} and {list(b.start_ne_m)}), closer than safety.min_separation_m "
                             f"{keep:g}: place every two at least that far apart")

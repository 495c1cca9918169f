"""The sensor array: its geometry, and where readings come from (the simulated plume or a CAN bus)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Callable, Literal, Union

import numpy as np

from pydantic import Field, model_validator

from gasswarm.can.protocol import GasArrayProtocol
from gasswarm.can.sensor_spec import CanSensorSpec
from gasswarm.can.validation import DEFAULT_STALE_S
from gasswarm.config.base import BodyPoint, PositiveFloat, Strict
from gasswarm.config.controllers import CalibrationConfig
from gasswarm.config.vehicle import VehicleConfig
from gasswarm.core.clock import ScaledClock
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.fields.mox_sensor import (DEFAULT_DECONVOLUTION_WINDOW_S, TGS2620_DECAY_S, TGS2620_RISE_S,
                                        MoxDeconvolver, MoxSensorModel)
from gasswarm.fields.plumes import PlumeModel
from gasswarm.sensors.can_array import CanSensorArray
from gasswarm.sensors.sensor_array import SensorArray
from gasswarm.sensors.simulated_array import SimulatedSensorArray


class RingGeometryConfig(Strict):
    """The paper's standard model: `count` sensors equally spaced on a circle."""

    kind: Literal["ring"]
    count: int = Field(6, ge=1, le=1000)
    radius_m: PositiveFloat = 0.25
    phase_deg: float = 0.0

    def build(self) -> SensorGeometry:
        return SensorGeometry.ring(self.count, self.radius_m, self.phase_deg)


class CustomGeometryConfig(Strict):
    """Sensor positions in the body frame, [x forward, y right] in metres."""

    kind: Literal["custom"]
    positions_body_m: list[BodyPoint] = Field(min_length=1)

    def build(self) -> SensorGeometry:
        return SensorGeometry(self.positions_body_m)


GeometryConfig = Annotated[Union[RingGeometryConfig, CustomGeometryConfig], Field(discriminator="kind")]


@dataclass(frozen=True)
class ArrayContext:
    """What a vehicle's array is built with, beyond its config section: the vehicle's config,
    the array's geometry, the plume (simulated arrays sample it), a seeded RNG, the clock, the log."""

    vehicle: VehicleConfig
    geometry: SensorGeometry
    plume: PlumeModel
    rng: np.random.Generator
    clock: ScaledClock
    log: Callable[[str], None]


class MoxDynamicsConfig(Strict):
    """Metal-oxide sensor response: first-order lag, separate rise and decay (TGS2620 defaults)."""

    kind: Literal["mox"]
    tau_rise_s: PositiveFloat = TGS2620_RISE_S
    tau_decay_s: PositiveFloat = TGS2620_DECAY_S

    def build(self) -> MoxSensorModel:
        return MoxSensorModel(self.tau_rise_s, self.tau_decay_s)


class MoxDeconvolveConfig(Strict):
    """Metal-oxide sensors' response inverted on board (MoxDeconvolver): the controllers read the
    exposure, not the lagging reading. Its noise is larger than the readings' (rising, 2.9 times
    at a 2 s window; falling, 11.8 times), so a hit threshold goes up with it: ten times the
    readings' noise times 2.9 in `gasswarm experiment turbulent`."""

    tau_rise_s: PositiveFloat = TGS2620_RISE_S
    tau_decay_s: PositiveFloat = TGS2620_DECAY_S
    window_s: PositiveFloat = DEFAULT_DECONVOLUTION_WINDOW_S  # the slope is taken over this long

    def build(self) -> MoxDeconvolver:
        return MoxDeconvolver(self.tau_rise_s, self.tau_decay_s, self.window_s)


def _deconvolving(array: SensorArray, deconvolve: MoxDeconvolveConfig | None) -> SensorArray:
    array.deconvolver = deconvolve.build() if deconvolve is not None else None
    return array


class SimulatedSensorsConfig(Strict):
    """Sensors that sample the scenario's plume at the vehicle's pose (noise, MOX lag, anemometer)."""

    kind: Literal["simulated"] = "simulated"
    geometry: GeometryConfig = RingGeometryConfig(kind="ring")
    noise_sigma: float = Field(0.0, ge=0)
    dynamics: MoxDynamicsConfig | None = None  # None: the sensors read the field instantly
    anemometer_sigma_mps: float = Field(0.0, ge=0)  # noise on the simulated anemometer's wind
    deconvolve: MoxDeconvolveConfig | None = None  # None: the controllers read what the sensors read

    @model_validator(mode="after")
    def _a_lag_to_invert(self) -> "SimulatedSensorsConfig":
        if self.deconvolve is not None and self.dynamics is None:
            raise ValueError("deconvolve inverts a MOX sensor's lag, and these sensors have none (no dynamics): "
                             "add dynamics: {kind: mox}, or remove deconvolve")
        return self

    def build_geometry(self) -> SensorGeometry:
        return self.geometry.build()

    def build_array(self, ctx: ArrayContext) -> SensorArray:
        return _deconvolving(SimulatedSensorArray(ctx.geometry, ctx.plume, self.noise_sigma, ctx.rng,
                                                  self.dynamics.build() if self.dynamics else None,
                                                  self.anemometer_sigma_mps), self.deconvolve)


class CanBusConfig(Strict):
    """A python-can bus, configured the python-can way: interface, channel, bitrate, and any
    further keyword arguments of that interface in `options`."""

    interface: str = Field(min_length=1)  # socketcan, pcan, slcan, kvaser, virtual, udp_multicast, ...
    channel: str | int | None = None
    bitrate: int | None = Field(None, gt=0)
    options: dict = Field(default_factory=dict)

    def kwargs(self, channel: str | int | None = None) -> dict:
        out = {"interface": self.interface, **self.options}
        chan = self.channel if channel is None else channel
        if chan is not None:
            out["channel"] = chan
        if self.bitrate is not None:
            out["bitrate"] = self.bitrate
        return out


class CanSensorConfig(Strict):
    """One sensor of a CAN array: its index on the bus, position and calibration."""

    index: int = Field(ge=0, le=255)
    position_body_m: BodyPoint
    gain: float = 0.1  # concentration = gain * raw + offset
    offset: float = 0.0
    raw_min: float = Field(1.0, ge=0, le=65535)
    raw_max: float = Field(65534.0, ge=0, le=65535)
    eq2: "CalibrationConfig | None" = None

    def build(self) -> CanSensorSpec:
        return CanSensorSpec(self.index, self.position_body_m, self.gain, self.offset, self.raw_min, self.raw_max,
                             self.eq2.build() if self.eq2 else None)


class CanSensorsConfig(Strict):
    """A gas-sensor array on a CAN bus (protocol in configs/gas_sensor_array.dbc)."""

    kind: Literal["can"]
    bus: CanBusConfig
    dbc: str = "gas_sensor_array.dbc"  # relative to the config file's folder, then to configs/
    node_id: int = Field(1, ge=0, le=127)  # vehicles may override it (can_node_id)
    measurement_base_id: int = Field(0x300, ge=0, le=0x7FF)
    status_base_id: int = Field(0x700, ge=0, le=0x7FF)
    stale_s: PositiveFloat = DEFAULT_STALE_S
    stuck_s: PositiveFloat | None = None
    board_timeout_s: PositiveFloat | None = 3.0
    sensors: list[CanSensorConfig] = Field(min_length=1)
    deconvolve: MoxDeconvolveConfig | None = None  # MOX sensors: their response inverted on board
    # for `gasswarm can-sim`, the emulated board:
    rate_hz: PositiveFloat = 50.0
    noise_sigma: float = Field(0.0, ge=0)

    @model_validator(mode="after")
    def _distances_from_the_exposure(self) -> "CanSensorsConfig":
        ranged = [i for i, c in enumerate(self.sensors) if c.eq2 is not None]
        if self.deconvolve is not None and ranged:
            raise ValueError(f"sensors[{ranged[0]}].eq2: the Eq. 2 distances are taken from the readings as read, "
                             "and deconvolve changes what the controller reads: use one of them")
        return self

    def build_geometry(self) -> SensorGeometry:
        return SensorGeometry([s.position_body_m for s in self.sensors])

    def protocol(self, node_id: int | None = None) -> GasArrayProtocol:
        return GasArrayProtocol(self.dbc, self.node_id if node_id is None else node_id,
                                self.measurement_base_id, self.status_base_id)

    def build_array(self, ctx: ArrayContext) -> SensorArray:
        v = ctx.vehicle
        return _deconvolving(CanSensorArray(self.bus.kwargs(v.can_channel), self.protocol(v.can_node_id),
                                            [s.build() for s in self.sensors], ctx.clock, self.stale_s, self.stuck_s,
                                            self.board_timeout_s, log=ctx.log, name=f"{v.name} sensors"),
                             self.deconvolve)


CanSensorConfig.model_rebuild()

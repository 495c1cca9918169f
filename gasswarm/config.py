"""Scenario configuration: YAML file -> validated pydantic model -> constructors.

`load_scenario(path)` is the only way in. Every mistake becomes a ConfigError whose message
names the file, the field, the value and what is allowed; the CLI prints it without a
traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from gasswarm.core.calibration import Eq2Calibration
from gasswarm.can.sensor_spec import CanSensorSpec
from gasswarm.can.protocol import DEFAULT_DBC, GasArrayProtocol
from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.dialect import signing_key
from gasswarm.bridge.can_validation import DEFAULT_STALE_S
from gasswarm.bridge.safety_envelope import (DEFAULT_MAX_ACCEL_MPS2, CircleFence, EnvelopeLimits, Geofence,
                                             PolygonFence)
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.controllers.base import Controller
from gasswarm.controllers.source_estimator import DEFAULT_ARRIVE_M, DEFAULT_SPEED_MPS, SourceEstimatorController
from gasswarm.controllers.stopping import StoppingRule
from gasswarm.controllers.vector_sum import (DEFAULT_LEAD_S, DEFAULT_SCALE_TIME_S, DEFAULT_SPEED_GAIN_MPS,
                                             DEFAULT_TURN_SPEED_FRAC,
                                             RESPONSE_DEAD_S, RESPONSE_TAU_S, GeometryError, VectorSumController,
                                             check_geometry)
from gasswarm.sim.link_faults import LinkFaults
from gasswarm.sim.mox_sensor import TGS2620_DECAY_S, TGS2620_RISE_S, MoxSensorModel
from gasswarm.sim.plumes import GaussianPlume, PlumeModel, SqrtDistancePlume
from gasswarm.sim.puff_plume import PuffPlume

PositiveFloat = Annotated[float, Field(gt=0)]
NEPoint = tuple[float, float]


class ConfigError(Exception):
    """A user's configuration mistake: printed as is, never with a traceback."""


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class OriginConfig(Strict):
    """Geodetic origin of the swarm's shared NED frame."""

    lat_deg: float = Field(ge=-90, le=90)
    lon_deg: float = Field(ge=-180, le=180)
    alt_amsl_m: float = 0.0

    def build(self) -> LocalFrame:
        return LocalFrame(self.lat_deg, self.lon_deg, self.alt_amsl_m)


class SqrtPlumeConfig(Strict):
    """The paper's Eq. 2 field: s = alpha * sqrt(beta - d) + gamma."""

    kind: Literal["sqrt_distance"]
    source_ne_m: NEPoint = (0.0, 0.0)
    alpha: PositiveFloat = 173.741
    beta: PositiveFloat = 55.0
    gamma: float = -288.49

    def build(self) -> PlumeModel:
        return SqrtDistancePlume(self.source_ne_m, self.alpha, self.beta, self.gamma)


class GaussianPlumeConfig(Strict):
    """Steady Gaussian plume (mg/m^3) of a continuous release in a constant wind."""

    kind: Literal["gaussian"]
    source_ne_m: NEPoint = (0.0, 0.0)
    source_height_m: float = Field(5.0, ge=0)
    emission_rate_gps: PositiveFloat = 1.0
    wind_speed_mps: PositiveFloat = 2.0
    wind_from_deg: float = Field(270.0, ge=0, le=360)
    stability: Literal["A", "B", "C", "D", "E", "F"] = "D"
    sigma0_m: PositiveFloat = 0.5

    def build(self) -> PlumeModel:
        return GaussianPlume(self.source_ne_m, self.source_height_m, self.emission_rate_gps,
                             self.wind_speed_mps, self.wind_from_deg, self.stability, self.sigma0_m)


class PuffPlumeConfig(Strict):
    """Time-varying plume of Gaussian puffs (after Farrell et al. 2002), in mg/m^3."""

    kind: Literal["puff"]
    source_ne_m: NEPoint = (0.0, 0.0)
    source_height_m: float = Field(5.0, ge=0)
    emission_rate_gps: PositiveFloat = 1.0
    release_rate_hz: PositiveFloat = 10.0
    wind_speed_mps: float = Field(1.0, ge=0)
    wind_from_deg: float = Field(270.0, ge=0, le=360)
    meander_sigma_mps: float = Field(0.3, ge=0)
    meander_tau_s: PositiveFloat = 5.0
    puff_walk_mps: float = Field(0.1, ge=0)
    sigma0_m: PositiveFloat = 0.1
    diffusivity_m2ps: float = Field(0.05, ge=0)
    max_age_s: PositiveFloat = 120.0
    warm_up_s: float = Field(60.0, ge=0)  # run before the flight so the plume is established
    seed: int = 0

    def build(self) -> PlumeModel:
        plume = PuffPlume(self.source_ne_m, self.source_height_m, self.emission_rate_gps, self.release_rate_hz,
                         self.wind_speed_mps, self.wind_from_deg, self.meander_sigma_mps, self.meander_tau_s,
                         self.puff_walk_mps, self.sigma0_m, self.diffusivity_m2ps, self.max_age_s,
                         rng=np.random.default_rng(self.seed))
        plume.warm_up(self.warm_up_s)
        return plume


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
    positions_body_m: list[NEPoint] = Field(min_length=1)

    def build(self) -> SensorGeometry:
        return SensorGeometry(self.positions_body_m)


class MoxDynamicsConfig(Strict):
    """Metal-oxide sensor response: first-order lag, separate rise and decay (TGS2620 defaults)."""

    kind: Literal["mox"]
    tau_rise_s: PositiveFloat = TGS2620_RISE_S
    tau_decay_s: PositiveFloat = TGS2620_DECAY_S

    def build(self) -> MoxSensorModel:
        return MoxSensorModel(self.tau_rise_s, self.tau_decay_s)


class SimulatedSensorsConfig(Strict):
    kind: Literal["simulated"] = "simulated"
    geometry: Annotated[Union[RingGeometryConfig, CustomGeometryConfig], Field(discriminator="kind")] = \
        RingGeometryConfig(kind="ring")
    noise_sigma: float = Field(0.0, ge=0)
    dynamics: MoxDynamicsConfig | None = None  # None: the sensors read the field instantly

    def build_geometry(self) -> SensorGeometry:
        return self.geometry.build()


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
    position_body_m: NEPoint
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
    # for `gasswarm can-sim`, the emulated board:
    rate_hz: PositiveFloat = 50.0
    noise_sigma: float = Field(0.0, ge=0)

    def build_geometry(self) -> SensorGeometry:
        return SensorGeometry([s.position_body_m for s in self.sensors])

    def protocol(self, node_id: int | None = None) -> GasArrayProtocol:
        return GasArrayProtocol(self.dbc, self.node_id if node_id is None else node_id,
                                self.measurement_base_id, self.status_base_id)


class StoppingConfig(Strict):
    """When a vehicle ends its search, from its own readings (see controllers/stopping.py)."""

    source_threshold: float | None = None
    confirm_ticks: int = Field(3, ge=1)
    no_progress_s: PositiveFloat | None = None
    min_gain_frac: float = Field(0.02, ge=0)

    def build(self) -> StoppingRule:
        return StoppingRule(self.source_threshold, self.confirm_ticks, self.no_progress_s, self.min_gain_frac)


class VectorSumConfig(Strict):
    kind: Literal["vector_sum"] = "vector_sum"
    speed_gain_mps: PositiveFloat = DEFAULT_SPEED_GAIN_MPS
    max_speed_mps: float = Field(3.0, gt=0, le=20)
    allow_unbalanced_geometry: bool = False
    # the heading is taken where the vehicle will be lead_s ahead, for the autopilot's response
    # lag (a dead time, then a first-order approach: controllers/vector_sum.py); lead_s 0: Eq. 1
    lead_s: float = Field(DEFAULT_LEAD_S, ge=0, le=5)
    response_dead_s: float = Field(RESPONSE_DEAD_S, ge=0, le=5)
    response_tau_s: float = Field(RESPONSE_TAU_S, gt=0, le=5)
    # turning round, slow to this fraction of the speed (the cosine to M); 1: constant speed
    turn_speed_frac: float = Field(DEFAULT_TURN_SPEED_FRAC, gt=0, le=1)
    # the field's length scale (mean / |gradient|) is covered in no less than this; 0: off
    scale_time_s: float = Field(DEFAULT_SCALE_TIME_S, ge=0, le=10)
    stopping: StoppingConfig = StoppingConfig()

    def build(self, geometry: SensorGeometry) -> VectorSumController:
        return VectorSumController(geometry, self.speed_gain_mps, self.max_speed_mps, self.stopping.build(),
                                   self.allow_unbalanced_geometry, lead_s=self.lead_s,
                                   response_dead_s=self.response_dead_s, response_tau_s=self.response_tau_s,
                                   turn_speed_frac=self.turn_speed_frac, scale_time_s=self.scale_time_s)


class CalibrationConfig(Strict):
    """The Eq. 2 fit s = alpha sqrt(beta - d) + gamma of the sensors (defaults: 1000 .. 100 over 0 .. 50 m)."""

    alpha: PositiveFloat = 173.741
    beta: PositiveFloat = 55.0
    gamma: float = -288.49

    def build(self) -> Eq2Calibration:
        return Eq2Calibration(self.alpha, self.beta, self.gamma)


class SourceEstimatorConfig(Strict):
    """Fits Eq. 2 to every reading along the path and flies to the estimated source."""

    kind: Literal["source_estimator"]
    speed_mps: float = Field(DEFAULT_SPEED_MPS, gt=0, le=20)
    calibration: CalibrationConfig = CalibrationConfig()
    history: int = Field(400, ge=10, le=100_000)
    approach_gain_per_s: PositiveFloat = 1.0
    arrive_m: PositiveFloat = DEFAULT_ARRIVE_M
    stopping: StoppingConfig | None = None

    def build(self, geometry: SensorGeometry) -> Controller:
        return SourceEstimatorController(self.calibration.build(), self.speed_mps, self.history,
                                         arrive_m=self.arrive_m, approach_gain_per_s=self.approach_gain_per_s,
                                         geometry=geometry, stopping=self.stopping.build() if self.stopping else None)


class PolicyConfig(Strict):
    """The REINFORCE policy (numpy inference): `path` to an exported .npz, default the shipped one."""

    kind: Literal["policy"]
    path: str | None = None
    speed_mps: float = Field(1.5, gt=0, le=20)
    # the RL world's Eq. 2 fit (gas_world.eq2_fit): 1000 at the source, 100 at 50 m, to 100 m
    calibration: CalibrationConfig = CalibrationConfig(alpha=307.279, beta=100.0, gamma=-2072.792)
    stopping: StoppingConfig | None = None

    def build(self, geometry: SensorGeometry) -> Controller:
        from gasswarm.controllers.policy import DEFAULT_POLICY, NumpyPolicy, PolicyController

        policy = NumpyPolicy.load(self.path or DEFAULT_POLICY)
        return PolicyController(policy, self.calibration.build(), self.speed_mps, geometry.radius_m,
                                self.stopping.build() if self.stopping else None)


class MockAutopilotConfig(Strict):
    """The runner starts the mock autopilot itself, one socket per vehicle."""

    kind: Literal["mock"]
    flavour: Literal["ardupilot", "px4"] = "ardupilot"
    speedup: float = Field(1.0, gt=0, le=100)
    transport: Literal["tcp", "udp"] | None = None
    base_port: int | None = Field(None, ge=1024, le=65000)
    ekf_ready_s: float = Field(5.0, ge=0)
    # GCS failsafe (FS_GCS_ENABLE / NAV_DLL_ACT): rtl or land when the bridge's heartbeat is
    # silent for gcs_timeout_s in flight. default: as shipped, off on ArduPilot, rtl after 10 s
    # on PX4 (multicopter airframes set NAV_DLL_ACT 2); gcs_timeout_s unset: 5 s / 10 s
    gcs_failsafe: Literal["default", "off", "rtl", "land"] = "default"
    gcs_timeout_s: PositiveFloat | None = None
    # how the vehicles answer a velocity setpoint: ideally (quick, no dead time), or "sitl": as
    # the flavour's SITL does (fitted dead time, lag, acceleration, jerk: sim/vehicle_dynamics.py)
    response: Literal["ideal", "sitl"] = "ideal"
    faults: LinkFaults = LinkFaults()  # fault injection (sim/link_faults.py)


class ExternalAutopilotConfig(Strict):
    """Autopilots the user started (SITL or real); `speedup` must equal SITL's SIM_SPEEDUP."""

    kind: Literal["external"]
    speedup: float = Field(1.0, gt=0, le=100)


class SitlAutopilotConfig(Strict):
    """Real autopilots in software, started by the runner: one ArduCopter SITL or PX4 SIH instance
    per vehicle at its start_ne_m, stopped at the end, console logs in the run directory."""

    kind: Literal["sitl"]
    flavour: Literal["ardupilot", "px4"]
    # the executable; unset: $ARDUPILOT_SITL / $PX4_SITL, then arducopter / px4 on PATH
    binary: str | None = None
    # ArduPilot: the parameter defaults file (its Tools/autotest/default_params/copter.parm);
    # unset: $ARDUPILOT_SITL_DEFAULTS, then a copter.parm beside the binary, if any
    defaults: str | None = None
    # PX4: the ROMFS folder (etc/ of a px4_sitl build); unset: $PX4_SITL_ETC, then ../etc of the binary
    etc: str | None = None
    model: str | None = None  # ArduPilot --model (default "+"), PX4_SIM_MODEL (default sihsim_quadx)
    speedup: float = Field(1.0, gt=0, le=20)  # ArduPilot --speedup, PX4_SIM_SPEED_FACTOR
    instance_base: int = Field(0, ge=0, le=50)  # ArduPilot: first -I (ports 5760 + 10 i)
    ready_timeout_s: PositiveFloat = 60.0  # wall seconds for each instance to start serving

    def build(self, names, sysids, homes, log_dir):
        """The SitlSwarm for these vehicles; ConfigError when a binary or file is missing."""
        import os

        from gasswarm.sim.sitl_process import SitlError, SitlSwarm, find_binary, plan_instances

        try:
            binary = find_binary(self.flavour, self.binary)
            defaults = etc = None
            if self.flavour == "ardupilot":
                given = self.defaults or os.environ.get("ARDUPILOT_SITL_DEFAULTS")
                defaults = Path(given) if given else binary.parent / "copter.parm"
                if not defaults.is_file():
                    if given:
                        raise SitlError(f"autopilot.defaults: {given!r} is not a file")
                    defaults = None
            else:
                given = self.etc or os.environ.get("PX4_SITL_ETC")
                etc = Path(given) if given else None
            instances = plan_instances(self.flavour, names, sysids, homes, self.instance_base)
            return SitlSwarm(self.flavour, binary, instances, self.speedup, log_dir, defaults, etc,
                             self.ready_timeout_s, self.model)
        except SitlError as e:
            raise ConfigError(str(e)) from None


class SigningConfig(Strict):
    """MAVLink 2 signing with this vehicle: one of key_hex (64 hex digits) or passphrase."""

    key_hex: str | None = Field(None, pattern=r"^[0-9a-fA-F]{64}$")
    passphrase: str | None = Field(None, min_length=8)

    @model_validator(mode="after")
    def _one(self) -> "SigningConfig":
        if (self.key_hex is None) == (self.passphrase is None):
            raise ValueError("give exactly one of key_hex (64 hex digits) or passphrase (8 characters or more)")
        return self

    def key(self) -> bytes:
        return signing_key(self.key_hex, self.passphrase)


class VehicleConfig(Strict):
    name: str = Field(min_length=1, max_length=32)
    sysid: int = Field(1, ge=1, le=254)
    connection: str | None = None  # pymavlink connection string; set by the runner for the mock
    start_ne_m: NEPoint | None = None  # spawn position on the mock autopilot
    can_node_id: int | None = Field(None, ge=0, le=127)  # this vehicle's sensor board, if not sensors.node_id
    can_channel: str | int | None = None  # this vehicle's CAN channel, if not sensors.bus.channel
    signing: SigningConfig | None = None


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


class CircleFenceConfig(Strict):
    kind: Literal["circle"]
    centre_ne_m: NEPoint = (0.0, 0.0)
    radius_m: PositiveFloat

    def build(self) -> Geofence:
        return CircleFence(tuple(self.centre_ne_m), self.radius_m)


class PolygonFenceConfig(Strict):
    kind: Literal["polygon"]
    vertices_ne_m: list[NEPoint] = Field(min_length=3)

    def build(self) -> Geofence:
        return PolygonFence(tuple(tuple(v) for v in self.vertices_ne_m))


class SafetyConfig(Strict):
    """The envelope every setpoint passes (bridge/safety_envelope.py) and the safe state."""

    max_speed_mps: PositiveFloat = 5.0
    max_climb_mps: PositiveFloat = 1.5
    max_accel_mps2: PositiveFloat = DEFAULT_MAX_ACCEL_MPS2
    min_separation_m: PositiveFloat | None = None  # None: no separation layer
    separation_gain_per_s: PositiveFloat = 0.5
    separation_buffer_m: float = Field(1.0, ge=0)  # kept on top of min_separation_m (telemetry lags)
    # the vehicle's real deceleration, for its stopping distance to another and to the fence
    # (default max_accel_mps2)
    braking_decel_mps2: PositiveFloat | None = None
    # s from a command to the vehicle braking on it (dead time + velocity time constant), for the
    # same stopping distances: v T + v^2 / 2a
    response_time_s: float = Field(0.0, ge=0, le=10)
    geofence: Annotated[Union[CircleFenceConfig, PolygonFenceConfig], Field(discriminator="kind")] | None = None
    fence_gain_per_s: PositiveFloat = 0.5
    alt_min_m: float | None = Field(None, ge=0)
    alt_max_m: float | None = Field(None, gt=0)
    # what every vehicle still flying is told on an abort (Ctrl-C, SIGTERM, internal error)
    safe_action: Literal["land", "rtl"] = "land"

    @model_validator(mode="after")
    def _band(self) -> "SafetyConfig":
        if self.alt_min_m is not None and self.alt_max_m is not None and self.alt_min_m >= self.alt_max_m:
            raise ValueError(f"alt_min_m ({self.alt_min_m:g}) must be below alt_max_m ({self.alt_max_m:g})")
        return self

    def build(self) -> EnvelopeLimits:
        return EnvelopeLimits(self.max_speed_mps, self.max_climb_mps, self.max_accel_mps2, self.min_separation_m,
                              self.separation_gain_per_s, separation_buffer_m=self.separation_buffer_m,
                              braking_decel_mps2=self.braking_decel_mps2,
                              response_time_s=self.response_time_s,
                              fence=self.geofence.build() if self.geofence else None,
                              fence_gain_per_s=self.fence_gain_per_s, alt_min_m=self.alt_min_m,
                              alt_max_m=self.alt_max_m)


class OutputConfig(Strict):
    dir: str = "runs"
    log_format: Literal["jsonl", "csv"] = "jsonl"


class ScenarioConfig(Strict):
    name: str = "scenario"
    seed: int = 0
    origin: OriginConfig
    plume: Annotated[Union[GaussianPlumeConfig, SqrtPlumeConfig, PuffPlumeConfig], Field(discriminator="kind")]
    sensors: Annotated[Union[SimulatedSensorsConfig, CanSensorsConfig], Field(discriminator="kind")] = \
        SimulatedSensorsConfig()
    controller: Annotated[Union[VectorSumConfig, SourceEstimatorConfig, PolicyConfig], Field(discriminator="kind")] = \
        VectorSumConfig()
    autopilot: Annotated[Union[MockAutopilotConfig, SitlAutopilotConfig, ExternalAutopilotConfig],
                         Field(discriminator="kind")]
    vehicles: list[VehicleConfig] = Field(min_length=1)
    flight: FlightConfig = FlightConfig()
    safety: SafetyConfig = SafetyConfig()
    output: OutputConfig = OutputConfig()

    @model_validator(mode="after")
    def _vehicles_fit_autopilot(self) -> "ScenarioConfig":
        names = [v.name for v in self.vehicles]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"vehicle names must be unique, repeated: {dupes}")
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
        if self.autopilot.kind == "sitl":
            sysids = [v.sysid for v in self.vehicles]
            if len(set(sysids)) != len(sysids):
                raise ValueError(f"vehicles: sysids must be unique with SITL, got {sysids}")
        if self.safety.alt_max_m is not None and self.flight.altitude_m > self.safety.alt_max_m:
            raise ValueError(f"flight.altitude_m ({self.flight.altitude_m:g}) is above safety.alt_max_m "
                             f"({self.safety.alt_max_m:g})")
        return self


# the discriminator tags pydantic puts in the location of a tagged union
UNION_TAGS = {"gaussian", "sqrt_distance", "puff", "ring", "custom", "mock", "sitl", "external", "vector_sum",
              "source_estimator", "policy", "simulated", "can", "circle", "polygon"}


def _format_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def format_validation_error(path: Path, err: ValidationError) -> str:
    lines = [f"{path}: invalid configuration ({err.error_count()} problem{'s' if err.error_count() > 1 else ''})"]
    for e in err.errors(include_url=False):
        loc = tuple(p for p in e["loc"] if p not in UNION_TAGS)
        value = e.get("input")
        shown = "" if e["type"] in ("missing",) or isinstance(value, dict) else f" (got {value!r})"
        lines.append(f"  {_format_loc(loc)}: {e['msg']}{shown}")
    return "\n".join(lines)


def parse_scenario(data: dict, source: str | Path = "<config>") -> ScenarioConfig:
    """Validate a decoded YAML mapping; raise ConfigError naming `source`."""
    path = Path(source)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of sections, got {type(data).__name__}")
    try:
        cfg = ScenarioConfig.model_validate(data)
    except ValidationError as e:
        raise ConfigError(format_validation_error(path, e)) from None
    if cfg.sensors.kind == "can":
        cfg = cfg.model_copy(update={"sensors": cfg.sensors.model_copy(update={"dbc": str(_find_dbc(cfg.sensors.dbc, path))})})
        indices = [s.index for s in cfg.sensors.sensors]
        if len(set(indices)) != len(indices):
            raise ConfigError(f"{path}: sensors.sensors: sensor indices must be unique, got {indices}")
    if cfg.controller.kind == "policy":
        from gasswarm.controllers.policy import DEFAULT_POLICY, NumpyPolicy

        try:
            policy = NumpyPolicy.load(cfg.controller.path or DEFAULT_POLICY)
        except ValueError as e:
            raise ConfigError(f"{path}: controller.path: {e}") from None
        n = policy.meta.get("n_sensors")
        if n != len(cfg.sensors.build_geometry().positions_body_m):
            raise ConfigError(f"{path}: controller: the policy was trained with {n} sensors, the array has "
                              f"{len(cfg.sensors.build_geometry().positions_body_m)}")
    try:
        geometry = cfg.sensors.build_geometry()
        if cfg.controller.kind == "vector_sum":
            check_geometry(geometry, cfg.controller.allow_unbalanced_geometry)
    except (GeometryError, ValueError) as e:
        raise ConfigError(f"{path}: sensors.geometry: {e}") from None
    return cfg


def _find_dbc(name: str, config_path: Path) -> Path:
    p = Path(name)
    for candidate in ([p] if p.is_absolute() else [config_path.parent / p, DEFAULT_DBC.parent / p]):
        if candidate.is_file():
            return candidate.resolve()
    raise ConfigError(f"{config_path}: sensors.dbc: file {name!r} not found next to the config or in configs/")


def read_yaml(path: str | Path) -> dict:
    """A YAML file as a mapping; ConfigError naming the file, and the line, on any problem."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read configuration: {e.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{path}: not valid YAML{where}: {getattr(e, 'problem', e)}") from None
    return data


def load_model(path: str | Path, model: type[BaseModel]) -> BaseModel:
    """Any config model from a YAML file, with the same error messages as scenarios."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping, got {type(data).__name__}")
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise ConfigError(format_validation_error(Path(path), e)) from None


def load_scenario(path: str | Path) -> ScenarioConfig:
    return parse_scenario(read_yaml(path), Path(path))


CanSensorConfig.model_rebuild()

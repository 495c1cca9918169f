"""The heading controller (vector-sum, source estimator, policy) and when it stops."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from gasswarm.controllers.base import Controller
from gasswarm.controllers.source_estimator import DEFAULT_ARRIVE_M, DEFAULT_SPEED_MPS, SourceEstimatorController
from gasswarm.controllers.stopping import StoppingRule
from gasswarm.core.calibration import Eq2Calibration
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.controllers.vector_sum import (DEFAULT_LEAD_S, DEFAULT_SCALE_TIME_S, DEFAULT_SPEED_GAIN_MPS,
                                             DEFAULT_TURN_SPEED_FRAC, RESPONSE_DEAD_S, RESPONSE_TAU_S,
                                             VectorSumController)
from gasswarm.config.base import PositiveFloat, Strict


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

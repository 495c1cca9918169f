"""The heading controller (vector-sum, source estimator, policy) and when it stops."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from gasswarm.controllers.base import Controller
from gasswarm.controllers.source_estimator import DEFAULT_ARRIVE_M, SourceEstimatorController
from gasswarm.controllers.source_estimator import DEFAULT_SPEED_MPS as ESTIMATOR_SPEED_MPS
from gasswarm.controllers.stopping import StoppingRule, UntilStoppingRule
from gasswarm.controllers.swarm_belief import STANDOFF_M
from gasswarm.controllers.source_belief import LEVEL_SIGMA
from gasswarm.core.calibration import DEFAULT_ALPHA, DEFAULT_BETA, DEFAULT_GAMMA, RL_WORLD_BETA_M, Eq2Calibration
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.controllers.vector_sum import (DEFAULT_LEAD_S, DEFAULT_SCALE_TIME_S, DEFAULT_SPEED_MPS,
                                             DEFAULT_TURN_SPEED_FRAC, VectorSumController)
from gasswarm.core.response import RESPONSES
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
    """The paper's vector sum (Eq. 1), with the live law on top (look-ahead, turn slowing)."""

    kind: Literal["vector_sum"] = "vector_sum"
    speed_mps: float = Field(DEFAULT_SPEED_MPS, gt=0, le=20)  # the cruise speed along M / |M|
    allow_unbalanced_geometry: bool = False
    # the heading is taken where the vehicle will be lead_s ahead, for the autopilot's response
    # lag (the response model's dead time and time constant, core/response.py); lead_s 0: Eq. 1
    lead_s: float = Field(DEFAULT_LEAD_S, ge=0, le=5)
    response: Literal["ardupilot", "px4", "ideal"] = "ardupilot"
    # turning round, slow to this fraction of the speed (the cosine to M); 1: constant speed
    turn_speed_frac: float = Field(DEFAULT_TURN_SPEED_FRAC, gt=0, le=1)
    # the field's length scale (mean / |gradient|) is covered in no less than this; 0: off
    scale_time_s: float = Field(DEFAULT_SCALE_TIME_S, ge=0, le=10)
    stopping: StoppingConfig = StoppingConfig()

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data):
        if isinstance(data, dict):
            gone = [f"controller.{old} is gone: use {new}" for old, new in (
                ("speed_gain_mps", "speed_mps (the cruise speed, m/s: M is normalised)"),
                ("max_speed_mps", "speed_mps (the cruise speed; safety.max_speed_mps bounds it)"),
                ("response_dead_s", "response: ardupilot|px4|ideal (core/response.py)"),
                ("response_tau_s", "response: ardupilot|px4|ideal (core/response.py)")) if old in data]
            if gone:
                raise ValueError("; ".join(gone))
        return data

    def build(self, geometry: SensorGeometry) -> Controller:
        return _with_stopping(VectorSumController(geometry, self.speed_mps, self.allow_unbalanced_geometry,
                                                  lead_s=self.lead_s, response=RESPONSES[self.response],
                                                  turn_speed_frac=self.turn_speed_frac,
                                                  scale_time_s=self.scale_time_s), self.stopping)


class CalibrationConfig(Strict):
    """The Eq. 2 fit s = alpha sqrt(beta - d) + gamma of the sensors (defaults: 1000 .. 100 over 0 .. 50 m)."""

    alpha: PositiveFloat = DEFAULT_ALPHA
    beta: PositiveFloat = DEFAULT_BETA
    gamma: float = DEFAULT_GAMMA

    @classmethod
    def of(cls, fit: Eq2Calibration) -> "CalibrationConfig":
        return cls(alpha=fit.alpha, beta=fit.beta, gamma=fit.gamma)

    def build(self) -> Eq2Calibration:
        return Eq2Calibration(self.alpha, self.beta, self.gamma)


class SourceEstimatorConfig(Strict):
    """Fits Eq. 2 to every reading along the path and flies to the estimated source."""

    kind: Literal["source_estimator"]
    speed_mps: float = Field(ESTIMATOR_SPEED_MPS, gt=0, le=20)
    calibration: CalibrationConfig = CalibrationConfig()
    history: int = Field(400, ge=10, le=100_000)
    approach_gain_per_s: PositiveFloat = 1.0
    arrive_m: PositiveFloat = DEFAULT_ARRIVE_M
    stopping: StoppingConfig | None = None

    def build(self, geometry: SensorGeometry) -> Controller:
        return _with_stopping(SourceEstimatorController(self.calibration.build(), self.speed_mps, self.history,
                                                        arrive_m=self.arrive_m,
                                                        approach_gain_per_s=self.approach_gain_per_s), self.stopping)


class PolicyConfig(Strict):
    """The learned policy (PPO or REINFORCE, numpy inference): `path` to an exported .npz,
    default the shipped one."""

    kind: Literal["policy"]
    path: str | None = None
    speed_mps: float = Field(1.5, gt=0, le=20)
    # the RL world's Eq. 2 fit (rl/world.py): 1000 at the source, 100 at 50 m, out to 100 m
    calibration: CalibrationConfig = CalibrationConfig.of(Eq2Calibration.spanning(RL_WORLD_BETA_M))
    stopping: StoppingConfig | None = None

    def build(self, geometry: SensorGeometry) -> Controller:
        from gasswarm.controllers.policy import DEFAULT_POLICY, NumpyPolicy, PolicyController

        policy = NumpyPolicy.load(self.path or DEFAULT_POLICY)
        return _with_stopping(PolicyController(policy, self.calibration.build(), self.speed_mps, geometry.radius_m),
                              self.stopping)


MAX_BELIEF_CELLS = 250_000  # a posterior this size costs milliseconds a tick


class SearchAreaConfig(Strict):
    """Where the source may be, in the local NED frame (m): the belief's grid covers it."""

    north_m: tuple[float, float] = (-15.0, 15.0)
    east_m: tuple[float, float] = (-15.0, 15.0)
    cell_m: PositiveFloat = 1.0

    @model_validator(mode="after")
    def _sized(self):
        (n0, n1), (e0, e1) = self.north_m, self.east_m
        if not (n0 < n1 and e0 < e1):
            raise ValueError(f"north_m and east_m must be [min, max] with min < max, got {list(self.north_m)}, "
                             f"{list(self.east_m)}")
        cells = (n1 - n0) * (e1 - e0) / self.cell_m ** 2
        if cells > MAX_BELIEF_CELLS:
            raise ValueError(f"{cells:.0f} cells of {self.cell_m:g} m, at most {MAX_BELIEF_CELLS} allowed: make "
                             f"cell_m larger or the area smaller")
        return self

    def build(self, level_sigma: float | None = LEVEL_SIGMA):
        from gasswarm.controllers.source_belief import SourceBelief

        (n0, n1), (e0, e1) = self.north_m, self.east_m
        return SourceBelief((n0, n1, e0, e1), self.cell_m, level_sigma=level_sigma)


class SurgeCastConfig(Strict):
    """Surge upwind on a hit, cast crosswind when the plume is lost (needs an anemometer)."""

    kind: Literal["surge_cast"]
    threshold: float  # a reading above this is a hit (the sensors' units)
    speed_mps: float = Field(1.0, gt=0, le=20)
    surge_s: float = Field(1.5, ge=0)
    cast_width_m: PositiveFloat = 1.5
    # MOX sensors: their decay time constant; a reading decaying that fast is no hit
    mox_decay_s: PositiveFloat | None = None
    stopping: StoppingConfig | None = None

    def build(self, geometry: SensorGeometry) -> Controller:
        from gasswarm.controllers.surge_cast import SurgeCastController

        return _with_stopping(SurgeCastController(self.threshold, self.speed_mps, self.surge_s, self.cast_width_m,
                                                  mox_decay_s=self.mox_decay_s), self.stopping)


class _BeliefConfig(Strict):
    threshold: float  # a reading above this is a hit (the sensors' units)
    speed_mps: float = Field(1.0, gt=0, le=20)
    search_area: SearchAreaConfig = SearchAreaConfig()
    mox_decay_s: PositiveFloat | None = None  # as surge_cast's
    reading_lag_s: float = Field(0.0, ge=0, le=30)  # a reading belongs where the vehicle was this long ago
    # a hit's level about the 1 / distance law, its spread in natural log (SourceBelief); null:
    # hits and misses only, whatever their level
    level_sigma: PositiveFloat | None = LEVEL_SIGMA
    stopping: StoppingConfig | None = None


class InfotaxisConfig(_BeliefConfig):
    """Infotaxis (Vergassola et al. 2007): move where the source posterior's entropy falls most.
    `infotaxis` alone (its own hits and misses), `swarm_infotaxis` with every reading the
    neighbours share (NAMED_VALUE_FLOAT "GAS") folded in too."""

    kind: Literal["infotaxis", "swarm_infotaxis"]

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data):
        if isinstance(data, dict) and "share" in data:
            raise ValueError("controller.share is gone for infotaxis: kind infotaxis flies on its own hits and "
                             "misses, kind swarm_infotaxis folds in the readings the others share")
        return data

    def build(self, geometry: SensorGeometry) -> Controller:
        from gasswarm.controllers.infotaxis import InfotaxisController

        return _with_stopping(InfotaxisController(self.search_area.build(self.level_sigma), self.threshold,
                                                  self.speed_mps, share=self.kind == "swarm_infotaxis",
                                                  mox_decay_s=self.mox_decay_s, reading_lag_s=self.reading_lag_s),
                              self.stopping)


class SwarmBeliefConfig(_BeliefConfig):
    """gasswarm's swarm method for intermittent plumes: a source posterior from the vehicle's own
    hits and misses and the readings its neighbours share (NAMED_VALUE_FLOAT "GAS")."""

    kind: Literal["swarm_belief"]
    share: bool = True  # fold the neighbours' readings in
    # m: the others wait this far from the likeliest place while one searches it; at least the
    # separation the safety layer keeps plus 0.5 m (ScenarioConfig checks it)
    standoff_m: float = Field(STANDOFF_M, gt=0, le=50)

    def build(self, geometry: SensorGeometry) -> Controller:
        from gasswarm.controllers.swarm_belief import SwarmBeliefController

        return _with_stopping(SwarmBeliefController(self.search_area.build(self.level_sigma), self.threshold,
                                                    self.speed_mps, standoff_m=self.standoff_m, share=self.share,
                                                    mox_decay_s=self.mox_decay_s, reading_lag_s=self.reading_lag_s),
                              self.stopping)


def _with_stopping(ctl, stopping: StoppingConfig | None):
    """The one way a search ends by the stopping rule on the mean level: the controller wrapped
    in it, when a rule that can fire is given."""
    if stopping is None or (stopping.source_threshold is None and stopping.no_progress_s is None):
        return ctl
    return UntilStoppingRule(ctl, stopping.build())

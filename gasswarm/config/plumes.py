"""The gas plume of a scenario: sqrt-distance, Gaussian or puff (fields/)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from gasswarm.config.base import NEPoint, PositiveFloat, Strict
from gasswarm.core.calibration import DEFAULT_ALPHA, DEFAULT_BETA, DEFAULT_GAMMA
from gasswarm.core.walls import Walls
from gasswarm.fields.plumes import GaussianPlume, PlumeModel, SqrtDistancePlume
from gasswarm.fields.puff_plume import PUFF, PuffPlume


class SqrtPlumeConfig(Strict):
    """The paper's Eq. 2 field: s = alpha * sqrt(beta - d) + gamma."""

    kind: Literal["sqrt_distance"]
    source_ne_m: NEPoint = (0.0, 0.0)
    alpha: PositiveFloat = DEFAULT_ALPHA
    beta: PositiveFloat = DEFAULT_BETA
    gamma: float = DEFAULT_GAMMA

    def build(self, walls: Walls | None = None) -> PlumeModel:
        """`walls` (the site map's): this field is a function of distance alone, no air goes round them."""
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

    def build(self, walls: Walls | None = None) -> PlumeModel:
        """`walls` (the site map's): a steady plume along the mean wind, no air goes round them."""
        return GaussianPlume(self.source_ne_m, self.source_height_m, self.emission_rate_gps,
                             self.wind_speed_mps, self.wind_from_deg, self.stability, self.sigma0_m)


class PuffPlumeConfig(Strict):
    """Time-varying plume of Gaussian puffs (after Farrell et al. 2002), in mg/m^3."""

    kind: Literal["puff"]
    source_ne_m: NEPoint = (0.0, 0.0)
    source_height_m: float = Field(5.0, ge=0)
    emission_rate_gps: PositiveFloat = PUFF.emission_rate_gps
    release_rate_hz: PositiveFloat = PUFF.release_rate_hz
    wind_speed_mps: float = Field(PUFF.wind_speed_mps, ge=0)
    wind_from_deg: float = Field(270.0, ge=0, le=360)
    meander_sigma_mps: float = Field(PUFF.meander_sigma_mps, ge=0)
    meander_tau_s: PositiveFloat = PUFF.meander_tau_s
    puff_walk_mps: float = Field(PUFF.puff_walk_mps, ge=0)
    sigma0_m: PositiveFloat = PUFF.sigma0_m
    diffusivity_m2ps: float = Field(PUFF.diffusivity_m2ps, ge=0)
    max_age_s: PositiveFloat = PUFF.max_age_s
    warm_up_s: float = Field(PUFF.warm_up_s, ge=0)  # run before the flight so the plume is established
    seed: int = 0
    # the meander varies across this region (north_min, north_max, east_min, east_max), m; None:
    # one meander for the whole field
    meander_region_m: tuple[float, float, float, float] | None = None
    def build(self, walls: Walls | None = None) -> PlumeModel:
        """`walls`: the site map's (config/site.py), which the puffs go round."""
        plume = PuffPlume(self.source_ne_m, self.source_height_m, self.emission_rate_gps, self.release_rate_hz,
                         self.wind_speed_mps, self.wind_from_deg, self.meander_sigma_mps, self.meander_tau_s,
                         self.puff_walk_mps, self.sigma0_m, self.diffusivity_m2ps, self.max_age_s,
                         rng=np.random.default_rng(self.seed), meander_region_m=self.meander_region_m,
                         walls_m=None if walls is None else walls.as_array())
        plume.warm_up(self.warm_up_s)
        return plume

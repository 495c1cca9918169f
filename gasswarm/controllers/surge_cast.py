"""SurgeCastController: the classic moth-inspired strategy for intermittent plumes.

On a hit (the highest reading above `threshold`) the robot surges upwind, against the wind its
anemometer measures, and keeps surging for `surge_s` after the last hit. Then it casts:
crosswind sweeps that reverse each time they have covered the cast width, which starts at
`cast_width_m` and grows by `cast_growth` each reversal up to `max_cast_width_m` (the plume has
moved: search wider). Before the first hit it casts too. Needs the wind (BatchObservation
.wind_ne_mps) and a valid sensor; without either the robot holds.
"""

from __future__ import annotations

import numpy as np

from gasswarm.controllers.batch_controller import BatchController, HitDetector, sensing
from gasswarm.core.batch import BatchCommand, BatchObservation


class SurgeCastController(BatchController):
    def __init__(self, threshold: float, speed_mps: float = 1.0, surge_s: float = 1.5, cast_width_m: float = 1.5,
                 cast_growth: float = 1.5, max_cast_width_m: float = 12.0, mox_decay_s: float | None = None) -> None:
        super().__init__()
        if not (speed_mps > 0 and surge_s >= 0 and cast_width_m > 0 and cast_growth >= 1 and max_cast_width_m > 0):
            raise ValueError(f"need speed_mps > 0, surge_s >= 0, cast_width_m > 0, cast_growth >= 1, "
                             f"max_cast_width_m > 0; got {speed_mps}, {surge_s}, {cast_width_m}, {cast_growth}, "
                             f"{max_cast_width_m}")
        self.hit = HitDetector(threshold, mox_decay_s)
        self.speed_mps, self.surge_s = float(speed_mps), float(surge_s)
        self.cast_width_m, self.cast_growth, self.max_cast_width_m = cast_width_m, cast_growth, max_cast_width_m
        self._shape = None
        self._surging = np.zeros((1, 1), dtype=bool)

    def reset(self) -> None:
        super().reset()
        self.hit.reset()
        self._shape = None

    def _allocate(self, shape) -> None:
        self._shape = shape
        self.since_hit_s = np.full(shape, np.inf)
        self.side = np.ones(shape)  # which way the cast goes (+1: left of the wind)
        self.swept_m = np.zeros(shape)
        self.width_m = np.full(shape, self.cast_width_m)

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        shape = obs.values.shape[:2]
        if self._shape != shape:
            self._allocate(shape)
        if obs.wind_ne_mps is None:
            self._surging = np.zeros(shape, dtype=bool)
            return BatchCommand(np.zeros((*shape, 2)), np.ones(shape, dtype=bool))
        wind = obs.wind_ne_mps
        speed = np.linalg.norm(wind, axis=-1, keepdims=True)
        up = np.where(speed > 1e-6, -wind / np.maximum(speed, 1e-12), 0.0)
        cross = np.stack([-up[..., 1], up[..., 0]], axis=-1)
        hit = self.hit(obs)
        self.since_hit_s = np.where(hit, 0.0, self.since_hit_s + obs.dt_s)
        surging = self.since_hit_s <= self.surge_s
        # a new cast starts narrow, centred on where the plume was lost
        self.width_m = np.where(surging, self.cast_width_m, self.width_m)
        self.swept_m = np.where(surging, -self.width_m / 2, self.swept_m + self.speed_mps * obs.dt_s)
        turn = ~surging & (self.swept_m >= self.width_m)
        self.side = np.where(turn, -self.side, self.side)
        self.swept_m = np.where(turn, 0.0, self.swept_m)
        self.width_m = np.where(turn, np.minimum(self.width_m * self.cast_growth, self.max_cast_width_m), self.width_m)
        heading = np.where(surging[..., None], up, self.side[..., None] * cross)
        self._surging = surging
        hold = (speed[..., 0] <= 1e-6) | ~sensing(obs)  # no wind, or no valid sensor: hold
        return BatchCommand(np.where(hold[..., None], 0.0, self.speed_mps * heading), hold)

    def describe(self) -> str:
        if self._shape is None or self._surging.shape != self._shape:
            return "no wind: holding"
        return "surging upwind" if self._surging[0, 0] else "casting crosswind"

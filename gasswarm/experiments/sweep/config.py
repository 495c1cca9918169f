"""SweepConfig: what a sweep's YAML holds, validated before any trial starts.

    train: train_paper.yaml          # a `gasswarm train` config: beside this file, or a shipped one
    overrides: {total_episodes: 2000}
    search:                          # TrainArgs fields; a dotted name reaches into world / ppo
      learning_rate: {grid: [0.001, 0.003]}
      entropy_coef: {loguniform: [0.001, 0.05]}
      world.shield: {choice: [true, false]}
    method: asha                     # grid | random | asha (random draws, early stopping)
    samples: 4                       # draws (random, asha); grid: repeats of the grid
    evaluate: {episodes: 500}        # the best policy on held-out maps (the train config's world)
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from gasswarm.config.loader import ConfigError, load_model, read_yaml
from gasswarm.rl.run import TrainArgs
from gasswarm.rl.world import WorldConfig

SHIPPED = Path(__file__).resolve().parents[2] / "configs"


class Space(BaseModel):
    """One field's values: exactly one of grid (every one, in every method), choice (one drawn
    per trial), uniform or loguniform [low, high]."""

    model_config = ConfigDict(extra="forbid")
    grid: list[Any] | None = None
    choice: list[Any] | None = None
    uniform: tuple[float, float] | None = None
    loguniform: tuple[float, float] | None = None

    @model_validator(mode="after")
    def _one(self) -> "Space":
        given = [k for k in ("grid", "choice", "uniform", "loguniform") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of grid, choice, uniform, loguniform, got {given or 'none'}")
        values = getattr(self, given[0])
        if given[0] in ("grid", "choice") and not values:
            raise ValueError(f"{given[0]} must list at least one value")
        if given[0] in ("uniform", "loguniform"):
            low, high = values
            if not (math.isfinite(low) and math.isfinite(high) and low < high):
                raise ValueError(f"{given[0]} must be [low, high] with low < high, got {list(values)}")
            if given[0] == "loguniform" and low <= 0:
                raise ValueError(f"loguniform needs low > 0, got {low}")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in ("grid", "choice", "uniform", "loguniform") if getattr(self, k) is not None)

    def candidates(self) -> list[Any]:
        """The values Tune gets: each listed one, or the bounds."""
        return list(getattr(self, self.kind))

    def probes(self) -> list[Any]:
        """Values that stand for the space when the config is checked: each listed one, or the
        bounds and a point between them (a draw is a float: an integer field takes no range)."""
        if self.kind in ("grid", "choice"):
            return self.candidates()
        low, high = getattr(self, self.kind)
        f = 0.381966  # the golden section: not an integer between integer bounds (a midpoint may be)
        between = low * (high / low) ** f if self.kind == "loguniform" else low + f * (high - low)
        return [low, between, high]


class AshaConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    grace_updates: int = Field(4, ge=1)  # updates every trial runs before it may be stopped
    reduction_factor: float = Field(2.0, gt=1)


class EvaluateConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    episodes: int = Field(500, ge=1)
    worlds: list[dict[str, Any]] = Field(default_factory=list)  # WorldConfig fields; none: the train world


class SweepConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    train: str
    overrides: dict[str, Any] = Field(default_factory=dict)
    search: dict[str, Space] = Field(min_length=1)
    method: Literal["grid", "random", "asha"] = "grid"
    samples: int = Field(1, ge=1)
    seed: int = 0  # the random draws
    max_concurrent: int | None = Field(None, ge=1)
    asha: AshaConfig = AshaConfig()
    evaluate: EvaluateConfig = EvaluateConfig()

    @model_validator(mode="after")
    def _grid_only(self) -> "SweepConfig":
        drawn = [k for k, s in self.search.items() if s.kind != "grid"]
        if self.method == "grid" and drawn:
            raise ValueError(f"method grid takes grid values only; {drawn} are drawn (use method random or asha)")
        if self.method == "grid" and self.samples > 1 and "seed" not in self.search:
            raise ValueError(f"samples {self.samples} with method grid repeats the same trials (each trains with "
                             "the config's seed): search seed as well, e.g. seed: {grid: [1, 2, 3]}")
        if self.method == "asha" and {"total_episodes", "batch_episodes"} & set(self.search):
            raise ValueError("method asha counts each trial's budget in updates: total_episodes and batch_episodes "
                             "cannot be searched with it")
        return self


def with_fields(base: dict, values: dict[str, Any]) -> dict:
    """base (a TrainArgs mapping) with each dotted field set."""
    out = copy.deepcopy(base)
    for dotted, value in values.items():
        node = out
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"{dotted}: {p} is not a group of fields")
        node[leaf] = value
    return out


def load_sweep(path: str | Path) -> tuple[SweepConfig, dict]:
    """(the sweep, its training config as a mapping with the overrides applied), or ConfigError
    naming the field, the value and what is allowed. Every searched value is tried on the
    training config here, before a trial is started."""
    path = Path(path)
    cfg = load_model(path, SweepConfig)
    train_path = path.parent / cfg.train
    if not train_path.exists():
        train_path = SHIPPED / cfg.train
    if not train_path.exists():
        raise ConfigError(f"{path}: train: {cfg.train!r} is neither beside it nor a shipped config "
                          f"({', '.join(sorted(p.name for p in SHIPPED.glob('train_*.yaml')))})")
    base = read_yaml(train_path)
    if not isinstance(base, dict):
        raise ConfigError(f"{train_path}: the top level must be a mapping")
    for field, values in [("overrides", [None])] + [(f"search.{k}", s.probes()) for k, s in cfg.search.items()]:
        for value in values:
            given = cfg.overrides if field == "overrides" else {field.removeprefix("search."): value}
            try:
                TrainArgs.model_validate(with_fields(with_fields(base, cfg.overrides), given)).worlds()
            except (ValidationError, ValueError) as e:
                detail = e.errors()[0]["msg"] if isinstance(e, ValidationError) else str(e)
                shown = cfg.overrides if field == "overrides" else f"{value:g}" if isinstance(value, float) else value
                raise ConfigError(f"{path}: {field}: {shown} does not make a valid training config: {detail}") from None
    for k, world in enumerate(cfg.evaluate.worlds):
        try:
            WorldConfig(**world)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{path}: evaluate.worlds[{k}]: {world!r} is not a world: {e}") from None
    return cfg, with_fields(base, cfg.overrides)

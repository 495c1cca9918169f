"""The one registry of controllers: each kind's name (one spelling: the config's `kind`, the
CLI's and every experiment's), its config model (its parameters, their defaults and checks)
and a line on what it is. A scenario's `controller:` section, `gasswarm evaluate --controller`,
`gasswarm experiment ... --controllers` and the experiments' own tables all build through it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Union

from pydantic import BaseModel, Field, ValidationError

from gasswarm.config.base import ConfigError, error_lines
from gasswarm.config.controllers import (InfotaxisConfig, PolicyConfig, SourceEstimatorConfig, SurgeCastConfig,
                                         SwarmBeliefConfig, VectorSumConfig)
from gasswarm.controllers.base import Controller
from gasswarm.core.sensor_frame import SensorGeometry


@dataclass(frozen=True)
class ControllerKind:
    name: str
    model: type[BaseModel]
    summary: str


KINDS: dict[str, ControllerKind] = {k.name: k for k in (
    ControllerKind("vector_sum", VectorSumConfig, "the paper's vector sum (Eq. 1), with the live law on top"),
    ControllerKind("source_estimator", SourceEstimatorConfig, "fits Eq. 2 to the readings along the path, flies there"),
    ControllerKind("policy", PolicyConfig, "the learned policy (PPO or REINFORCE), numpy inference"),
    ControllerKind("surge_cast", SurgeCastConfig, "surge upwind on a hit, cast crosswind (an anemometer)"),
    ControllerKind("infotaxis", InfotaxisConfig, "infotaxis: the source posterior's entropy, alone"),
    ControllerKind("swarm_infotaxis", InfotaxisConfig, "infotaxis with the neighbours' shared readings"),
    ControllerKind("swarm_belief", SwarmBeliefConfig, "gasswarm's swarm method for intermittent plumes"),
)}

# the scenario's `controller:` section: one of the registered models, by `kind`
ControllerConfig = Annotated[Union[tuple(dict.fromkeys(k.model for k in KINDS.values()))],  # noqa: UP007
                             Field(discriminator="kind")]


def names() -> list[str]:
    return list(KINDS)


def controller_config(name: str, **params) -> BaseModel:
    """The validated config of `name` with `params` (ConfigError naming the field and the value)."""
    kind = KINDS.get(name)
    if kind is None:
        raise ConfigError(f"controller {name!r} unknown; one of: {', '.join(KINDS)}")
    try:
        return kind.model.model_validate({**params, "kind": name})
    except ValidationError as e:
        raise ConfigError(f"controller {name}: {'; '.join(error_lines(e, model=kind.model))}") from None


def build_controller(name: str, geometry: SensorGeometry, **params) -> Controller:
    """The controller `name` for a vehicle with this sensor geometry."""
    return controller_config(name, **params).build(geometry)

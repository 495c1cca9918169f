"""The one registry of controllers: every kind's name (one spelling: the config's `kind`, the
CLI's and every experiment's), found in the entry-point group `gasswarm.controllers`, ours
(pyproject.toml) and any installed plugin's alike, and `kind: plugin` for a class path.

A scenario's `controller:` section, `gasswarm evaluate --controller`, `gasswarm experiment ...
--controllers`, the gym envs' ControllerAgent and the experiments' own tables all build
through it. Ours register their config models; a plugin registers its Controller class,
whose `Params` (a pydantic model) checks its parameters as ours are checked.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, PrivateAttr, ValidationError, field_validator,
                      model_serializer, model_validator)

from gasswarm.config import plugins
from gasswarm.config.base import ConfigError, error_lines
from gasswarm.config.controllers import StoppingConfig, VectorSumConfig, _with_stopping
from gasswarm.controllers.base import Controller
from gasswarm.controllers.one_at_a_time import OneAtATime
from gasswarm.controllers.plugin_guard import PluginGuard
from gasswarm.core.sensor_frame import SensorGeometry

GROUP = "gasswarm.controllers"


class PluginControllerConfig(BaseModel):
    """A controller from outside gasswarm: `kind: plugin` with `class: "package.module:Class"`
    and `params`, or an installed package's kind (its params beside `kind`). Built as
    `Class(geometry, **params)` behind PluginGuard; `stopping:` as for ours."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    kind: str = "plugin"
    class_path: str = Field(alias="class", min_length=1)
    params: dict = Field(default_factory=dict)
    stopping: StoppingConfig | None = None
    _cls: Any = PrivateAttr(None)
    _kwargs: dict = PrivateAttr(default_factory=dict)

    @field_validator("class_path")
    @classmethod
    def _loads(cls, path: str) -> str:
        _plugin_class(path)
        return path

    @field_validator("params")
    @classmethod
    def _params_fit(cls, params: dict, info) -> dict:
        path = info.data.get("class_path")
        if path is not None:  # else the class's own error is the one to read
            plugins.checked_params(_plugin_class(path), params, f"controller plugin ({path})")
        return params

    @model_validator(mode="after")
    def _built_from(self):
        self._cls = _plugin_class(self.class_path)
        self._kwargs = plugins.checked_params(self._cls, self.params, self.label)
        return self

    @model_serializer
    def _as_written(self) -> dict:
        """As a scenario writes it (model_dump round-trips through the scenario's validation)."""
        stopping = None if self.stopping is None else self.stopping.model_dump()
        if self.kind == "plugin":
            return {"kind": "plugin", "class": self.class_path, "params": dict(self.params), "stopping": stopping}
        return {"kind": self.kind, **self.params, "stopping": stopping}

    @property
    def label(self) -> str:
        name = f"controller plugin {self.kind!r}" if self.kind != "plugin" else "controller plugin"
        return f"{name} ({self.class_path})"

    @property
    def batched(self) -> bool:
        return callable(getattr(self._cls, "decide_batch", None))

    def build(self, geometry: SensorGeometry) -> Controller:
        try:
            inner = self._cls(geometry, **self._kwargs)
        except Exception as e:  # noqa: BLE001 - the plugin's constructor is the plugin's
            raise ConfigError(f"{self.label}: building it failed: {type(e).__name__}: {e}") from None
        return _with_stopping(PluginGuard(inner, self.label), self.stopping)

    def build_batch(self, geometry: SensorGeometry):
        """What the simulators fly: its own decide_batch, or one instance per robot."""
        if self.batched:
            return self._cls(geometry, **self._kwargs)
        return OneAtATime(self.build)


def _plugin_class(path: str):
    target = plugins.load(path, f"controller plugin class {path!r}")
    plugins.check_class(target, Controller, f"controller plugin ({path})", ("decide",))
    return target


def _validate(value):
    """A `controller:` mapping -> its kind's validated model (pydantic locates nested errors)."""
    return plugins.validated_section(value, GROUP, "vector_sum", PluginControllerConfig, _plugin_class, ("stopping",))


# the scenario's `controller:` section: any registered kind, or kind plugin
ControllerConfig = Annotated[Any, BeforeValidator(_validate)]
DEFAULT = VectorSumConfig()


def names() -> list[str]:
    """Every registered kind (not imported: listing them loads nothing)."""
    return list(plugins.registered(GROUP))


def controller_config(name: str, **params) -> BaseModel:
    """The validated config of `name` with `params` (ConfigError naming the field and the value)."""
    try:
        return _validate({**params, "kind": name})
    except ValidationError as e:
        target = None if name == "plugin" else plugins.resolve(GROUP, name)
        model = target if plugins.is_config_model(target) else plugins.params_model(target)
        raise ConfigError(f"controller {name}: {'; '.join(error_lines(e, model=model))}") from None
    except ValueError as e:
        raise ConfigError(f"controller {name}: {e}") from None


def accepted_params(name: str, params: dict) -> dict:
    """The experiment's standard parameters `name` takes: all of them for ours (each
    experiment knows ours), those its Params declares for a plugin."""
    target = _target(name)
    return params if plugins.is_config_model(target) else plugins.accepted(target, params)


def is_batched(name: str) -> bool:
    """Whether `name` decides for a whole batch at once (else one robot at a time)."""
    target = _target(name)
    return plugins.is_config_model(target) or callable(getattr(target, "decide_batch", None))


def _target(name: str):
    try:
        return plugins.resolve(GROUP, name)
    except plugins.PluginError as e:
        raise ConfigError(str(e)) from None


def build_controller(name: str, geometry: SensorGeometry, **params) -> Controller:
    """The controller `name` for a vehicle with this sensor geometry, as the bridge flies it."""
    return controller_config(name, **params).build(geometry)


def build_batch_controller(name: str, geometry: SensorGeometry, **params):
    """`name` as the simulators fly it: with decide_batch (a plugin without one, one robot at a time)."""
    cfg = controller_config(name, **params)
    return cfg.build_batch(geometry) if isinstance(cfg, PluginControllerConfig) else cfg.build(geometry)

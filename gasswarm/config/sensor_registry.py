"""The one registry of sensor backends: `sensors.kind` is any name in the entry-point group
`gasswarm.sensors` (ours, `simulated` and `can`, registered in pyproject.toml, and any
installed plugin's), or `plugin` with a class path.

A plugin's board is a SensorArray subclass (gasswarm.api), built per vehicle as
`Class(geometry, **params)`: `geometry` from the section's own `geometry:` (ring or custom, as
for simulated sensors), `params` checked by `Class.Params` when it has one. A vehicle's
`sensor_params` are merged over `params` (its own serial port, its own address).
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, field_validator, model_serializer

from gasswarm.config import plugins
from gasswarm.config.base import ConfigError
from gasswarm.config.sensors import ArrayContext, GeometryConfig, RingGeometryConfig, SimulatedSensorsConfig
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.sensors.sensor_array import SensorArray

GROUP = "gasswarm.sensors"


def _board_class(path: str):
    target = plugins.load(path, f"sensors plugin class {path!r}")
    if isinstance(target, type) and not issubclass(target, SensorArray):
        raise plugins.PluginError(f"sensors plugin ({path}): {target.__name__} is not a gasswarm.api.SensorArray")
    plugins.check_class(target, SensorArray, f"sensors plugin ({path})", ("_sample",))
    return target


class PluginSensorsConfig(BaseModel):
    """A sensor board from outside gasswarm: `kind: plugin` with `class:` and `params`, or an
    installed package's kind (its params beside `kind`)."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    kind: str = "plugin"
    class_path: str = Field(alias="class", min_length=1)
    geometry: GeometryConfig = RingGeometryConfig(kind="ring")
    params: dict = Field(default_factory=dict)

    @field_validator("class_path")
    @classmethod
    def _loads(cls, path: str) -> str:
        _board_class(path)
        return path

    @field_validator("params")
    @classmethod
    def _params_fit(cls, params: dict, info) -> dict:
        path = info.data.get("class_path")
        if path is not None:
            plugins.checked_params(_board_class(path), params, f"sensors plugin ({path})")
        return params

    @model_serializer
    def _as_written(self) -> dict:
        geometry = self.geometry.model_dump()
        if self.kind == "plugin":
            return {"kind": "plugin", "class": self.class_path, "geometry": geometry, "params": dict(self.params)}
        return {"kind": self.kind, "geometry": geometry, **self.params}

    @property
    def label(self) -> str:
        return f"sensors plugin {self.kind!r} ({self.class_path})" if self.kind != "plugin" else \
            f"sensors plugin ({self.class_path})"

    def build_geometry(self) -> SensorGeometry:
        return self.geometry.build()

    def build_array(self, ctx: ArrayContext) -> SensorArray:
        cls = _board_class(self.class_path)
        merged = {**self.params, **ctx.vehicle.sensor_params}
        try:
            kwargs = plugins.checked_params(cls, merged, self.label)
        except (ValueError, plugins.PluginError) as e:  # a vehicle's sensor_params that do not fit
            raise ConfigError(f"vehicles {ctx.vehicle.name}: sensor_params: {e}") from None
        try:
            array = cls(ctx.geometry, **kwargs)
        except Exception as e:  # noqa: BLE001 - the board's own constructor (its port, its address)
            raise ConfigError(f"{self.label}: opening it for {ctx.vehicle.name} failed: {type(e).__name__}: {e}") \
                from None
        if array.geometry.count != ctx.geometry.count:
            array.close()
            raise ConfigError(f"{self.label}: the board has {array.geometry.count} sensors, sensors.geometry "
                              f"{ctx.geometry.count}")
        return array


def _validate(value):
    return plugins.validated_section(value, GROUP, "simulated", PluginSensorsConfig, _board_class, ("geometry",))


# the scenario's `sensors:` section
SensorsConfig = Annotated[Any, BeforeValidator(_validate)]
DEFAULT = SimulatedSensorsConfig()


def names() -> list[str]:
    return list(plugins.registered(GROUP))

"""YAML file -> validated model: the only way in, and every mistake as a ConfigError naming the
file, the field, the value and what is allowed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from pydantic import BaseModel, ValidationError

from gasswarm.can.protocol import DEFAULT_DBC
from gasswarm.config import plugins
from gasswarm.config.base import ConfigError, error_lines
from gasswarm.config.sensor_registry import PluginSensorsConfig
from gasswarm.config.scenario import ScenarioConfig
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.controllers.vector_sum import GeometryError, check_geometry


# the discriminator tags pydantic puts in the location of a tagged union
UNION_TAGS = {"gaussian", "sqrt_distance", "puff", "ring", "custom", "mock", "sitl", "external", "simulated", "can",
              "circle", "polygon"}


def format_validation_error(path: Path, err: ValidationError) -> str:
    lines = [f"{path}: invalid configuration ({err.error_count()} problem{'s' if err.error_count() > 1 else ''})"]
    return "\n".join(lines + [f"  {line}" for line in error_lines(err, UNION_TAGS)])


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
    _check_sensor_params(path, cfg)
    if cfg.controller.kind == "policy":
        from gasswarm.controllers.policy import DEFAULT_POLICY, NumpyPolicy

        try:
            policy = NumpyPolicy.load(cfg.controller.path or DEFAULT_POLICY)
        except ValueError as e:
            raise ConfigError(f"{path}: controller.path: {e}") from None
        n = policy.meta.get("n_sensors")
        body = cfg.sensors.build_geometry().positions_body_m
        if n != len(body):
            raise ConfigError(f"{path}: controller: the policy was trained with {n} sensors, the array has "
                              f"{len(body)}")
        _check_formation(path, policy.meta.get("observation") or {}, body)
    try:
        geometry = cfg.sensors.build_geometry()
        if cfg.controller.kind == "vector_sum":
            check_geometry(geometry, cfg.controller.allow_unbalanced_geometry)
    except (GeometryError, ValueError) as e:
        raise ConfigError(f"{path}: sensors.geometry: {e}") from None
    return cfg


def _check_sensor_params(path: Path, cfg: ScenarioConfig) -> None:
    """A vehicle's sensor_params: for a plugin board only, and they must fit its params."""
    given = [v.name for v in cfg.vehicles if v.sensor_params]
    if not given:
        return
    if not isinstance(cfg.sensors, PluginSensorsConfig):
        raise ConfigError(f"{path}: vehicles {given}: sensor_params are for a plugin sensor board; sensors.kind "
                          f"is {cfg.sensors.kind!r}")
    cls = plugins.load(cfg.sensors.class_path)
    for v in cfg.vehicles:
        try:
            plugins.checked_params(cls, {**cfg.sensors.params, **v.sensor_params}, cfg.sensors.label)
        except ValidationError as e:
            raise ConfigError(f"{path}: vehicles {v.name}: sensor_params: {'; '.join(error_lines(e))}") from None
        except plugins.PluginError as e:
            raise ConfigError(f"{path}: vehicles {v.name}: sensor_params: {e}") from None


def _check_formation(path: Path, seen: dict, body_m: np.ndarray) -> None:
    """A policy trained on one fixed formation flies only that one: its state carries no sensor
    positions, so another layout would give it wrong headings without a word."""
    if seen.get("formation") != "fixed":
        return
    want = [float(a) for a in seen["sensor_angles_deg"]]
    have = [float(a) for a in SensorGeometry(body_m).angles_deg]
    off = np.abs((np.subtract(have, want) + 180.0) % 360.0 - 180.0)
    if off.max() > 1.0:
        raise ConfigError(f"{path}: controller: the policy was trained with sensors at "
                          f"{[round(a, 1) for a in want]} deg (body frame, in this order); sensors.geometry puts "
                          f"them at {[round(a, 1) for a in have]} deg")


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

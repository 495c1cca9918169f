"""Plugins: what a class path or an installed package's entry point names, loaded and checked.

Two entry-point groups, one per hardware-facing concept: `gasswarm.controllers` and
`gasswarm.sensors`. gasswarm's own kinds are registered in them too (pyproject.toml), so every
kind, ours or a plugin's, is found the one way. An entry point names either a config model (a
pydantic model with `kind` and a build method: ours) or a plugin class (a Controller or a
SensorArray subclass, built as `Cls(geometry, **params)`, its params checked by `Cls.Params`).
Nothing is imported until a kind is asked for, so one broken plugin breaks only itself.
"""

from __future__ import annotations

import functools
import importlib
import inspect
from dataclasses import dataclass
from importlib import metadata

from pydantic import BaseModel

from gasswarm.api import API_VERSION

GROUPS = ("gasswarm.controllers", "gasswarm.sensors")


class PluginError(ValueError):
    """A plugin that cannot be used: the message names it and why."""


@dataclass(frozen=True)
class Registered:
    name: str
    target: str  # "package.module:Attr"
    distribution: str  # the installed package that registers it ("gasswarm": ours)


@functools.lru_cache(maxsize=None)
def registered(group: str) -> dict[str, tuple[Registered, ...]]:
    """Every name registered in `group`, with every distribution that registers it (two are a
    clash, refused when the name is used)."""
    out: dict[str, list[Registered]] = {}
    for ep in metadata.entry_points(group=group):
        dist = ep.dist.name if getattr(ep, "dist", None) is not None else "?"
        entry = Registered(ep.name, ep.value, dist)
        if entry not in out.setdefault(ep.name, []):
            out[ep.name].append(entry)
    return {k: tuple(v) for k, v in sorted(out.items())}


def resolve(group: str, name: str):
    """The object `name` is registered as in `group` (PluginError if unknown, clashing, or
    not importable)."""
    found = registered(group).get(name)
    what = group.removeprefix("gasswarm.").rstrip("s")
    if not found:
        spelt = name.replace("-", "_")
        hint = f" (it is spelt {spelt})" if spelt in registered(group) else ""
        raise PluginError(f"{what} kind {name!r} unknown{hint}; one of: {', '.join(registered(group)) or 'none'}, "
                          f"or kind plugin with class: \"package.module:ClassName\"")
    if len(found) > 1:
        raise PluginError(f"{what} kind {name!r} is registered by {len(found)} packages: "
                          f"{', '.join(f'{r.distribution} ({r.target})' for r in found)}; uninstall one")
    return load(found[0].target, f"{what} kind {name!r} ({found[0].distribution})")


@functools.lru_cache(maxsize=None)
def load(path: str, what: str = "class"):
    """`package.module:Attr` imported (PluginError naming the path and the import error)."""
    module, _, attr = path.partition(":")
    if not module or not attr:
        raise PluginError(f"{what}: {path!r} is not a class path; write \"package.module:ClassName\"")
    try:
        obj = importlib.import_module(module)
    except Exception as e:  # noqa: BLE001 - any failure while importing a user's module
        raise PluginError(f"{what}: cannot import {module!r} ({type(e).__name__}: {e})") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PluginError(f"{what}: module {module!r} has no {attr!r}") from None
    return obj


def validated_section(value, group: str, default_kind: str, plugin_model: type[BaseModel], check, carried: tuple):
    """A scenario's `controller:` or `sensors:` mapping -> its kind's validated model: ours (a
    config model gasswarm registers) as it is; `kind: plugin` by `plugin_model`; another
    package's kind as `plugin_model` of its class (checked by `check(class_path)`), its params
    beside `kind` (located there), the `carried` keys (stopping, geometry) kept as they are."""
    if isinstance(value, BaseModel):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"must be a mapping with a kind, got {type(value).__name__}")
    kind = value.get("kind", default_kind)
    if not isinstance(kind, str):
        raise ValueError(f"kind must be a name, got {kind!r}")
    if kind == "plugin":
        return plugin_model.model_validate(value)
    try:
        target = resolve(group, kind)
    except PluginError as e:
        raise ValueError(str(e)) from None
    entry = registered(group)[kind][0]
    if is_config_model(target) and entry.distribution == "gasswarm":
        return target.model_validate({**value, "kind": kind})  # ours; another package's is a plugin class
    check(entry.target)
    params = {k: v for k, v in value.items() if k != "kind" and k not in carried}
    checked_params(target, params, kind)  # located here: <section>.<field>
    return plugin_model.model_validate({"kind": kind, "class": entry.target, "params": params,
                                        **{k: value[k] for k in carried if k in value}})


def is_config_model(obj) -> bool:
    return isinstance(obj, type) and issubclass(obj, BaseModel) and "kind" in obj.model_fields


def check_class(cls, base: type, label: str, needs: tuple[str, ...]) -> None:
    """cls is a class of `base`'s contract, of this API version (PluginError otherwise)."""
    if not isinstance(cls, type):
        raise PluginError(f"{label}: is a {type(cls).__name__}, not a class")
    missing = [m for m in needs if not callable(getattr(cls, m, None))]
    if missing:
        raise PluginError(f"{label}: {cls.__name__} has no {', '.join(missing)}(): a {base.__name__} needs "
                          f"{', '.join(needs)}")
    if getattr(cls, "__abstractmethods__", None):
        raise PluginError(f"{label}: {cls.__name__} leaves {', '.join(sorted(cls.__abstractmethods__))} "
                          "unimplemented")
    version = getattr(cls, "api_version", API_VERSION)
    if version != API_VERSION:
        raise PluginError(f"{label}: {cls.__name__} is written for gasswarm plugin API {version}; this gasswarm "
                          f"has API {API_VERSION} (gasswarm.api, docs/plugins.md)")


def params_model(cls) -> type[BaseModel] | None:
    model = getattr(cls, "Params", None)
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def checked_params(cls, params: dict, label: str) -> dict:
    """The constructor's keyword arguments: `params` validated by cls.Params (pydantic raises
    its ValidationError, located by the caller), or without Params, matched to the signature."""
    model = params_model(cls)
    if model is not None:
        valid = model.model_validate(params)
        return {name: getattr(valid, name) for name in type(valid).model_fields}
    try:
        inspect.signature(cls).bind(None, **params)
    except TypeError as e:
        raise PluginError(f"{label}: params {sorted(params)} do not fit {cls.__name__}{inspect.signature(cls)}: "
                          f"{e}") from None
    return dict(params)


def accepted(cls, params: dict) -> dict:
    """Those of `params` the plugin takes (its Params' fields, or its constructor's keywords):
    how an experiment hands its standard parameters (speed_mps, threshold, ...) to a plugin."""
    model = params_model(cls)
    if model is not None:
        names = set(model.model_fields)
    else:
        sig = inspect.signature(cls).parameters
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.values()):
            return dict(params)
        names = set(sig)
    return {k: v for k, v in params.items() if k in names}


def summary(obj) -> str:
    """A kind's line for `gasswarm plugins`: its own docstring's first sentence, else its module's."""
    text = obj.__dict__.get("__doc__") if isinstance(obj, type) else getattr(obj, "__doc__", None)
    if not text:
        text = inspect.getmodule(obj).__doc__ if inspect.getmodule(obj) else ""
    first = " ".join((text or "").strip().split("\n\n")[0].split())
    return first.split(". ")[0].rstrip(".")

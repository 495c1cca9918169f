"""Command-line flags from a pydantic model: one flag per field, with the field's default, bounds
and description, so a model (MockOptions, LinkFaults) is the only definition of its options."""

from __future__ import annotations

import argparse
import json
import typing
from pathlib import Path

from pydantic import BaseModel, ValidationError

from gasswarm.config import ConfigError, format_validation_error


def flag_name(name: str, prefix: str = "", clashes: tuple[str, ...] = ()) -> str:
    """`--loss-pct` for loss_pct; `--PREFIX-seed` for a name in `clashes` (it would collide)."""
    return "--" + (prefix if name in clashes else "") + name.replace("_", "-")


def _choices(annotation) -> list | None:
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) is typing.Literal:
        return list(typing.get_args(annotation))
    for a in args:  # Optional[Literal[...]]
        if typing.get_origin(a) is typing.Literal:
            return list(typing.get_args(a))
    return None


def add_model_flags(parser: argparse.ArgumentParser, model: type[BaseModel], dest: str, title: str | None = None,
                    skip: tuple[str, ...] = (), prefix: str = "", clashes: tuple[str, ...] = ()) -> None:
    """A flag per field of `model` (values validated by the model, not by argparse), and
    `--{dest}-json` with all of them as one JSON object."""
    g = parser.add_argument_group(title) if title else parser
    for name, field in model.model_fields.items():
        if name in skip:
            continue
        choices = _choices(field.annotation)
        shown = f"default {field.default!r}" if field.default is not None else "default: unset"
        text = f"{field.description}; {shown}" if field.description else shown
        g.add_argument(flag_name(name, prefix, clashes), dest=f"{dest}_{name}", default=None,
                       metavar="{" + ",".join(map(str, choices)) + "}" if choices else "V", help=text)
    g.add_argument(f"--{dest.replace('_', '-')}-json", dest=f"{dest}_json", default=None,
                   help="all of them as one JSON object (flags given as well override it)")


def model_from_flags(args: argparse.Namespace, model: type[BaseModel], dest: str, skip: tuple[str, ...] = (),
                     prefix: str = "", clashes: tuple[str, ...] = (), base: dict | None = None,
                     over: dict | None = None) -> BaseModel:
    """The model from the flags add_model_flags() made: `base`, then the JSON flag, then each
    flag, then `over`; a ConfigError names the flag."""
    data = {**(base or {}), **json_flag(args, dest)}
    for name, field in model.model_fields.items():
        value = None if name in skip else getattr(args, f"{dest}_{name}")
        if value is not None:
            data[name] = [x for x in value.split(",") if x] if "tuple" in str(field.annotation) else value
    data.update(over or {})
    try:
        return model.model_validate(data)
    except ValidationError as e:
        text = format_validation_error(Path("command line"), e)
        for name in model.model_fields:
            text = text.replace(f"\n  {name}:", f"\n  {flag_name(name, prefix, clashes)}:")
        raise ConfigError(text) from None


def json_flag(args: argparse.Namespace, dest: str) -> dict:
    """The object given with `--{dest}-json`, {} without it."""
    text = getattr(args, f"{dest}_json")
    try:
        data = json.loads(text) if text else {}
    except json.JSONDecodeError as e:
        raise ConfigError(f"--{dest.replace('_', '-')}-json: not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"--{dest.replace('_', '-')}-json: expected a JSON object, got {text!r}")
    return data

"""What every config model shares: the error a user's mistake becomes, strict models."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError

PositiveFloat = Annotated[float, Field(gt=0)]
NEPoint = tuple[float, float]  # (north, east) in the local NED frame, metres from the origin
BodyPoint = tuple[float, float]  # (forward, right) in the vehicle's body frame, metres from its centre


class ConfigError(Exception):
    """A user's configuration mistake: printed as is, never with a traceback."""


def error_lines(err: ValidationError, skip: frozenset = frozenset(), model: type[BaseModel] | None = None) -> list[str]:
    """Each of pydantic's errors as "field: what is wrong (got value)", the field's path without
    the `skip` parts (a tagged union's tags); an unknown field of `model` with the ones it has."""
    lines = []
    for e in err.errors(include_url=False):
        loc = tuple(p for p in e["loc"] if p not in skip)
        where = ""
        for part in loc:
            where += f"[{part}]" if isinstance(part, int) else (f".{part}" if where else str(part))
        value = e.get("input")
        shown = "" if e["type"] == "missing" or isinstance(value, dict) else f" (got {value!r})"
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden" and model is not None and len(loc) == 1:
            msg += f"; the fields are: {', '.join(model.model_fields)}"
        lines.append(f"{where}: {msg}{shown}" if where else f"{msg}{shown}")  # a model's own check names its fields
    return lines


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

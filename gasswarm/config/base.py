"""What every config model shares: the error a user's mistake becomes, strict models."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

PositiveFloat = Annotated[float, Field(gt=0)]
NEPoint = tuple[float, float]  # (north, east) in the local NED frame, metres from the origin
BodyPoint = tuple[float, float]  # (forward, right) in the vehicle's body frame, metres from its centre


class ConfigError(Exception):
    """A user's configuration mistake: printed as is, never with a traceback."""


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

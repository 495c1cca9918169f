"""Plugins as a user writes them, against gasswarm.api alone, for the tests: good ones and each
kind of bad one (imported by class path: `tests.plugin_samples:Name`)."""

from __future__ import annotations

import math
import time

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gasswarm.api import Command, Controller, SensorArray


class Northward(Controller):
    """Flies north at speed_mps; after `fail_after` decisions it misbehaves as `how` says."""

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        speed_mps: float = Field(1.0, gt=0)
        fail_after: int | None = None
        how: str = "raise"  # raise | nan | none | shape | block
        block_s: float = 30.0

    def __init__(self, geometry, speed_mps=1.0, fail_after=None, how="raise", block_s=30.0):
        self.speed_mps, self.fail_after, self.how, self.block_s = speed_mps, fail_after, how, block_s
        self.calls = 0

    def decide(self, frame, state):
        self.calls += 1
        if self.fail_after is not None and self.calls > self.fail_after:
            if self.how == "raise":
                raise ZeroDivisionError("the plugin divided by zero")
            if self.how == "nan":
                return Command(vel_ne_mps=(math.nan, 0.0))
            if self.how == "none":
                return None
            if self.how == "shape":
                return Command(vel_ne_mps=(1.0, 0.0, 0.0))
            if self.how == "block":
                time.sleep(self.block_s)
        return Command(vel_ne_mps=(self.speed_mps, 0.0), reason="north")


class NoParamsModel(Controller):
    """Its params checked against its constructor's signature."""

    def __init__(self, geometry, gain=1.0):
        self.gain = gain

    def decide(self, frame, state):
        return Command.stop("never moves")


class NoDecide:
    def __init__(self, geometry):
        pass


class FutureApi(Northward):
    api_version = 2


class FixedBoard(SensorArray):
    """Reads `values` on every sensor (a bench board)."""

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        level: float = 10.0
        port: str = "none"

    def __init__(self, geometry, level=10.0, port="none"):
        super().__init__(geometry)
        self.level, self.port = level, port

    def _sample(self, state, time_s):
        return np.full(self.geometry.count, self.level), np.ones(self.geometry.count, dtype=bool)


class NotABoard:
    def __init__(self, geometry):
        pass

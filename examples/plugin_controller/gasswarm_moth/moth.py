"""MothCast: the surge-and-cast program of a male moth following a pheromone plume.

A moth that meets the plume surges upwind, and steers towards the antenna that smells more.
When it loses the plume it keeps surging a little longer, then casts: it zigzags across the
wind, each sweep wider than the last, drifting upwind, until it meets the plume again (Kennedy
1983; Kanzaki et al. 1992). Here the two antennae are the sensors on either side of the wind
line, and the wind comes from the vehicle's anemometer (frame.wind_ne_mps). In still air (no
anemometer, or no wind) it steers by its antennae alone (tropotaxis): it holds its course and
turns towards the side that smells more, and turns round when the plume is stronger behind.

Written against gasswarm.api only. It has no decide_batch: gasswarm's simulators fly it one
robot at a time.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gasswarm.api import Command, Controller, SensorFrame, SensorGeometry, VehicleState


class MothCast(Controller):
    api_version = 1

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")

        threshold: float = Field(1.0, description="a reading above this is a hit (the sensors' units)")
        speed_mps: float = Field(1.5, gt=0, le=10)
        surge_s: float = Field(2.0, ge=0, description="surge on this long after the last hit")
        cast_s: float = Field(2.0, gt=0, description="the first crosswind sweep's duration; each one is longer")
        cast_growth: float = Field(1.3, ge=1.0)
        steer_gain: float = Field(1.0, ge=0, description="towards the antenna that smells more")
        source_level: float | None = Field(None, description="a reading this high: the source is found")
        turn_deg: float = Field(30.0, gt=0, le=90, description="in still air: the turn per tick towards the stronger side")

    def __init__(self, geometry: SensorGeometry, threshold: float = 1.0, speed_mps: float = 1.5,
                 surge_s: float = 2.0, cast_s: float = 2.0, cast_growth: float = 1.3, steer_gain: float = 1.0,
                 source_level: float | None = None, turn_deg: float = 30.0) -> None:
        self.geometry = geometry
        self.threshold, self.speed_mps, self.surge_s = threshold, speed_mps, surge_s
        self.cast_s, self.cast_growth, self.steer_gain, self.source_level = cast_s, cast_growth, steer_gain, source_level
        self.turn_rad = math.radians(turn_deg)
        self.reset()

    def reset(self) -> None:
        self._last_hit_s: float | None = None
        self._sweep = 0  # casting sweeps made since the plume was lost
        self._sweep_end_s = -math.inf
        self._course: np.ndarray | None = None  # still air: the unit course it holds

    def senses(self, frame: SensorFrame, state: VehicleState) -> bool:
        return bool(frame.valid.sum() >= 2) and math.isfinite(state.yaw_rad)

    def decide(self, frame: SensorFrame, state: VehicleState) -> Command:
        if not self.senses(frame, state):
            return Command.stop("moth: fewer than two valid sensors, or no heading")
        level = float(frame.values[frame.valid].max())
        if self.source_level is not None and level >= self.source_level:
            return Command.stop(f"moth: reading {level:.1f} at the source", done=True, outcome="source_found")
        wind = None if frame.wind_ne_mps is None else np.asarray(frame.wind_ne_mps, dtype=float)
        if wind is None or float(np.hypot(*wind)) < 0.1:
            return self._still_air(frame, state)
        upwind = -wind / float(np.hypot(*wind))
        across = np.array([-upwind[1], upwind[0]])  # left of the upwind heading
        now = frame.time_s
        if level > self.threshold:
            self._last_hit_s, self._sweep, self._sweep_end_s = now, 0, -math.inf
        if self._last_hit_s is not None and now - self._last_hit_s <= self.surge_s:
            side = self._antennae(frame, state, across)
            heading = upwind + self.steer_gain * side * across
            return self._fly(heading, "moth: surge")
        if now >= self._sweep_end_s:  # a new sweep, to the other side, longer
            self._sweep += 1
            self._sweep_end_s = now + self.cast_s * self.cast_growth ** (self._sweep - 1)
        sign = 1.0 if self._sweep % 2 else -1.0
        return self._fly(sign * across + 0.3 * upwind, f"moth: cast {self._sweep}")

    def _still_air(self, frame: SensorFrame, state: VehicleState) -> Command:
        """Tropotaxis: hold the course, turn towards the stronger antenna; turn round (a loop)
        when the readings behind are stronger than ahead."""
        if self._course is None:
            self._course = np.array([math.cos(state.yaw_rad), math.sin(state.yaw_rad)])
        course = self._course
        left = np.array([-course[1], course[0]])
        side = self._antennae(frame, state, left)
        ahead = self._antennae(frame, state, course)
        turn = self.turn_rad * (1.0 if side > 0 else -1.0 if side < 0 else 0.0)
        if ahead < 0:  # the plume is stronger behind: loop round towards the stronger side
            turn = 3 * self.turn_rad * (1.0 if side >= 0 else -1.0)
        c, s = math.cos(turn), math.sin(turn)
        self._course = np.array([c * course[0] - s * course[1], s * course[0] + c * course[1]])
        return self._fly(self._course, "moth: still air, by the antennae")

    def _antennae(self, frame: SensorFrame, state: VehicleState, across: np.ndarray) -> float:
        """(left - right) / (left + right) of the readings either side of the line along `across`'s
        normal (the wind line; in still air, the course), in [-1, 1]."""
        offsets = frame.geometry.rotate_to_ned(state.yaw_rad) @ across
        left = frame.valid & (offsets > 1e-9)
        right = frame.valid & (offsets < -1e-9)
        if not (left.any() and right.any()):
            return 0.0
        a, b = float(frame.values[left].mean()), float(frame.values[right].mean())
        return (a - b) / max(abs(a) + abs(b), 1e-9)

    def _fly(self, heading: np.ndarray, why: str) -> Command:
        n = float(np.hypot(*heading))
        v = heading / n * self.speed_mps
        return Command(vel_ne_mps=(float(v[0]), float(v[1])), reason=why)

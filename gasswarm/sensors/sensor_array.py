"""SensorArray: the hardware boundary for gas sensors.

Template method, after python-can's BusABC: the public `read()` owns time stamping, shape
checks and calibration; a backend overrides one small `_sample()` that returns raw values and
their validity. The simulated array and the CAN array sit behind the same interface.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Callable

import numpy as np

from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.fields.mox_sensor import MoxDeconvolver

Calibration = Callable[[np.ndarray], np.ndarray]


def identity(raw: np.ndarray) -> np.ndarray:
    return raw


class SensorArray(ABC):
    """An array of gas sensors mounted on one vehicle. With a `deconvolver` (MOX sensors, the
    config's `sensors.deconvolve`), every reading is the exposure its response was driven by,
    not the lagging reading (fields/mox_sensor.py); a sensor invalid in the last window (warming
    up, stale, stuck: a finite raw value the validator refused) is invalid until a window has
    passed, since its slope would mix that value in."""

    deconvolver: MoxDeconvolver | None = None

    def __init__(self, geometry: SensorGeometry, calibration: Calibration = identity) -> None:
        self.geometry = geometry
        self.calibration = calibration

    def read(self, state: VehicleState, time_s: float) -> SensorFrame:
        """The latest reading of every sensor, with the vehicle at `state`, stamped `time_s`."""
        raw, valid, *extra = self._sample(state, time_s)
        raw = np.asarray(raw, dtype=float)
        values = self.calibration(raw)
        valid = np.asarray(valid, dtype=bool) & np.isfinite(raw)
        if self.deconvolver is not None:
            values = self.deconvolver.update(np.where(valid, values, np.nan), time_s)
            valid = valid & np.isfinite(values)
        return SensorFrame(time_s=time_s, raw=raw, values=values, valid=valid,
                           geometry=self.geometry, **(extra[0] if extra else {}))

    @abstractmethod
    def _sample(self, state: VehicleState, time_s: float) -> tuple:
        """(raw (N,), valid (N,)) of the sensors now, optionally with a dict of further
        SensorFrame fields (age_s, distance_m)."""

    supports_frame_events = False  # True where wait_new_frame() really waits for the hardware

    def wait_new_frame(self, timeout_s: float) -> bool:
        """Block until the array has a fresh reading of its sensors or `timeout_s` (vehicle s)
        has passed; True if fresh. Backends that are sampled on demand have no such event."""
        return False

    def add_frame_listener(self, fn) -> None:
        """Have fn() called (from the array's own thread) on each fresh reading, where
        supports_frame_events; it must return at once."""
        raise NotImplementedError(f"{type(self).__name__} is sampled on demand: it has no frame events")

    def close(self) -> None:
        """Release the hardware, if any."""

"""CanSensorSpec: one sensor of a CAN gas board, where it sits and how its raw counts read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gasswarm.core.calibration import Eq2Calibration


@dataclass(frozen=True)
class CanSensorSpec:
    """One sensor of the array: where it sits and how its raw counts are read."""

    index: int  # SensorIndex on the bus
    position_body_m: tuple[float, float]
    gain: float = 0.1  # concentration = gain * raw + offset
    offset: float = 0.0
    raw_min: float = 1.0  # readings outside [raw_min, raw_max] are out of range
    raw_max: float = 65534.0
    eq2: Eq2Calibration | None = None  # this sensor's distance fit

    def raw_for(self, value: np.ndarray) -> np.ndarray:
        """Inverse calibration, for an emulated board: the counts that read as `value`."""
        return np.clip(np.rint((np.asarray(value, dtype=float) - self.offset) / self.gain), 0, 65535)

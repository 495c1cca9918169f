"""Calibration of a gas sensor's reading: the paper's Eq. 2 fit and its inversion to distance."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Eq2Calibration:
    """s = alpha * sqrt(beta - d) + gamma (paper Eq. 2), fitted per sensor type.

    `distance()` inverts it: the sensor-to-source distance (m) a reading implies, clipped to
    [0, beta] (a reading above the fit's maximum means 'at the source', below gamma 'beyond beta').
    Defaults span 1000 at the source to 100 at 50 m.
    """

    alpha: float = 173.741
    beta: float = 55.0
    gamma: float = -288.49

    @classmethod
    def spanning(cls, beta: float, near: float = 1000.0, far: float = 100.0, far_m: float = 50.0) -> "Eq2Calibration":
        """The fit with this beta that reads `near` at the source and `far` at `far_m` metres."""
        if beta <= far_m:
            raise ValueError(f"beta must exceed {far_m} m to cover it, got {beta}")
        alpha = (near - far) / (np.sqrt(beta) - np.sqrt(beta - far_m))
        return cls(float(alpha), float(beta), float(near - alpha * np.sqrt(beta)))

    def __post_init__(self) -> None:
        if not (self.alpha > 0 and self.beta > 0):
            raise ValueError(f"alpha and beta must be > 0, got alpha={self.alpha}, beta={self.beta}")

    def value(self, distance_m) -> np.ndarray:
        return self.alpha * np.sqrt(np.maximum(self.beta - np.asarray(distance_m, dtype=float), 0.0)) + self.gamma

    def distance(self, value) -> np.ndarray:
        root = np.clip((np.asarray(value, dtype=float) - self.gamma) / self.alpha, 0.0, np.sqrt(self.beta))
        return self.beta - root**2

    def distance_sigma(self, distance_m, value_sigma: float) -> np.ndarray:
        """1-sigma distance error from a reading error `value_sigma` (first order): 2 sigma sqrt(beta-d) / alpha."""
        return 2.0 * value_sigma * np.sqrt(np.clip(self.beta - np.asarray(distance_m, dtype=float), 0.0, None)) / self.alpha

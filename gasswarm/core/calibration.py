"""Calibration of a gas sensor's reading: the paper's Eq. 2 fit and its inversion to distance."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


# The paper's range: 1000 at the source, 100 at 50 m. The sensor-count study's beta (Sect. 4.1's
# field) and the RL world's (its map's diagonal is 71 m): every default Eq. 2 fit is one of these
NEAR, FAR, FAR_M = 1000.0, 100.0, 50.0
STUDY_BETA_M = 55.0
RL_WORLD_BETA_M = 100.0


def _spanning(beta: float, near: float = NEAR, far: float = FAR, far_m: float = FAR_M) -> tuple[float, float, float]:
    if beta <= far_m:
        raise ValueError(f"beta must exceed {far_m} m to cover it, got {beta}")
    alpha = (near - far) / (np.sqrt(beta) - np.sqrt(beta - far_m))
    return float(alpha), float(beta), float(near - alpha * np.sqrt(beta))


DEFAULT_ALPHA, DEFAULT_BETA, DEFAULT_GAMMA = _spanning(STUDY_BETA_M)


@dataclass(frozen=True)
class Eq2Calibration:
    """s = alpha * sqrt(beta - d) + gamma (paper Eq. 2), fitted per sensor type.

    `distance()` inverts it: the sensor-to-source distance (m) a reading implies, clipped to
    [0, beta] (a reading above the fit's maximum means 'at the source', below gamma 'beyond beta').
    Defaults span 1000 at the source to 100 at 50 m, over beta = 55 m: the one default, which
    the plumes, the configs and the controllers take from here.
    """

    alpha: float = DEFAULT_ALPHA
    beta: float = DEFAULT_BETA
    gamma: float = DEFAULT_GAMMA

    @classmethod
    def spanning(cls, beta: float, near: float = NEAR, far: float = FAR, far_m: float = FAR_M) -> "Eq2Calibration":
        """The fit with this beta that reads `near` at the source and `far` at `far_m` metres."""
        return cls(*_spanning(beta, near, far, far_m))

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

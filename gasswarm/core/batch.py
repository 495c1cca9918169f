"""The batched side of the Controller interface: one call decides for E episodes x R robots."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BatchObservation:
    """What every robot has this tick, as (E, R, ...) arrays.

    values, valid: (E, R, N) sensor readings and validity. basis_ned_m: (E, R, N, 2) centre-to-
    sensor vectors in the map frame. pos_ne_m: (E, R, 2) own positions. dt_s: the tick length.
    """

    values: np.ndarray
    valid: np.ndarray
    basis_ned_m: np.ndarray
    pos_ne_m: np.ndarray
    dt_s: float
    distances_m: np.ndarray | None = None  # (E, R, N) per-sensor Eq. 2 distances, if calibrated per sensor


@dataclass(frozen=True)
class BatchCommand:
    vel_ne_mps: np.ndarray  # (E, R, 2)
    hold: np.ndarray  # (E, R) bool: no usable heading this tick (the velocity is zero)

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
    wind_ne_mps: np.ndarray | None = None  # (E, R, 2) the wind each robot measures, if it has an anemometer
    shared: "SharedReadings | None" = None  # what each robot has heard from the others
    vel_ne_mps: np.ndarray | None = None  # (E, R, 2) each robot's velocity over the ground; None: at rest
    yaw_rad: np.ndarray | None = None  # (E, R) headings (the basis is rotated by them); None: all 0


@dataclass(frozen=True)
class SharedReadings:
    """What each robot has heard from the others over the network, as (E, R, R, ...) arrays:
    [e, i, j] is robot i's latest message from robot j (the diagonal is never set). A message
    carries the sender's position and one reading (its mean level, as a MAVLink
    NAMED_VALUE_FLOAT would), so nothing but that can be shared.

    pos_ne_m (E, R, R, 2), value (E, R, R), fresh (E, R, R) bool: the message arrived since
    the last tick (a reading is evidence once, when it arrives)."""

    pos_ne_m: np.ndarray
    value: np.ndarray
    fresh: np.ndarray


@dataclass(frozen=True)
class BatchCommand:
    vel_ne_mps: np.ndarray  # (E, R, 2)
    hold: np.ndarray  # (E, R) bool: no usable heading this tick (the velocity is zero)

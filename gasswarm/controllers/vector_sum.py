"""The paper's vector-sum controller (Sect. 3.1, Eq. 1): M = sum_k s_k v_k."""

from __future__ import annotations

import numpy as np

from gasswarm.bridge.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.bridge.vehicle_state import VehicleState
from gasswarm.controllers.base import Controller
from gasswarm.controllers.batch import BatchCommand, BatchObservation
from gasswarm.controllers.command import Command
from gasswarm.controllers.stopping import StoppingRule

MIN_SENSORS = 3
# |sum v_k| below this fraction of sum |v_k| counts as zero (sensor positions are measured).
BALANCE_TOLERANCE = 1e-3


class GeometryError(ValueError):
    """A sensor geometry the vector-sum method cannot use."""


def vector_sum(values: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Eq. 1, M = sum_k s_k v_k, with the mean reading taken out first.

    values (..., N), basis (..., N, 2) -> M (..., 2). For a balanced geometry (sum v_k = 0)
    subtracting the mean changes nothing, so this is Eq. 1 exactly; when sensors drop out and
    the remaining basis no longer sums to zero, it stops the common level from biasing M
    towards sum v_k. Works on batches.
    """
    values = np.asarray(values, dtype=float)
    centred = values - values.mean(axis=-1, keepdims=True)
    return np.einsum("...n,...nk->...k", centred, np.asarray(basis, dtype=float))


def masked_vector_sum(values: np.ndarray, valid: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """vector_sum over the valid sensors only, batched: (..., N), (..., N), (..., N, 2) ->
    (M (..., 2), number of valid sensors (...))."""
    valid = np.asarray(valid, dtype=bool)
    count = valid.sum(axis=-1)
    v = np.where(valid, values, 0.0)
    mean = v.sum(axis=-1, keepdims=True) / np.maximum(count, 1)[..., None]
    centred = np.where(valid, v - mean, 0.0)
    return np.einsum("...n,...nk->...k", centred, np.asarray(basis, dtype=float)), count


def check_geometry(geometry: SensorGeometry, allow_unbalanced: bool = False) -> None:
    """Raise GeometryError unless the geometry suits the vector-sum method."""
    if geometry.count < MIN_SENSORS:
        raise GeometryError(f"vector-sum needs at least {MIN_SENSORS} sensors, got {geometry.count}")
    scale = np.linalg.norm(geometry.positions_body_m, axis=1).sum()
    if scale == 0:
        raise GeometryError("all sensors sit at the frame centre: no direction can be found")
    imbalance = np.linalg.norm(geometry.basis_sum_m)
    if imbalance > BALANCE_TOLERANCE * scale and not allow_unbalanced:
        sx, sy = geometry.basis_sum_m
        raise GeometryError(
            f"sensor basis vectors sum to ({sx:.3f}, {sy:.3f}) m, not zero; vector-sum then drifts "
            "that way (paper Sect. 3.1). Balance the sensor positions or set "
            "allow_unbalanced_geometry: true")


class VectorSumController(Controller):
    """Fly along M / |M| at `speed_gain_mps` (capped at `max_speed_mps`), until the stopping rule fires."""

    def __init__(self, geometry: SensorGeometry, speed_gain_mps: float = 1.0, max_speed_mps: float = 3.0,
                 stopping: StoppingRule | None = None, allow_unbalanced: bool = False,
                 min_gradient: float = 1e-9) -> None:
        check_geometry(geometry, allow_unbalanced)
        if speed_gain_mps <= 0 or max_speed_mps <= 0:
            raise ValueError(f"speeds must be > 0, got gain {speed_gain_mps}, max {max_speed_mps}")
        self.geometry = geometry
        self.speed_mps = min(speed_gain_mps, max_speed_mps)
        self.stopping = stopping or StoppingRule()
        self.min_gradient = min_gradient
        self._done: Command | None = None

    def reset(self) -> None:
        self.stopping.reset()
        self._done = None

    def decide(self, frame: SensorFrame, state: VehicleState) -> Command:
        if self._done is not None:  # a finished search stays finished
            return self._done
        valid = frame.valid
        if valid.sum() < MIN_SENSORS:
            return Command.stop(f"{int(valid.sum())} valid sensors, vector-sum needs {MIN_SENSORS}: holding")
        outcome = self.stopping.update(frame.time_s, frame.mean_valid())
        if outcome is not None:
            self._done = Command.stop(f"stopping rule: {outcome}", done=True, outcome=outcome)
            return self._done
        basis = self.geometry.rotate_to_ned(state.yaw_rad)[valid]
        m = vector_sum(frame.values[valid], basis)
        norm = float(np.linalg.norm(m))
        if norm <= self.min_gradient:
            return Command.stop("no gradient across the sensors: holding")
        v = self.speed_mps * m / norm
        return Command(vel_ne_mps=(float(v[0]), float(v[1])), reason="following M")

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        """The same law for E x R robots at once (the stopping rule is per vehicle: not applied)."""
        m, count = masked_vector_sum(obs.values, obs.valid, obs.basis_ned_m)
        norm = np.linalg.norm(m, axis=-1)
        hold = (count < MIN_SENSORS) | (norm <= self.min_gradient)
        vel = np.where(hold[..., None], 0.0, self.speed_mps * m / np.where(hold, 1.0, norm)[..., None])
        return BatchCommand(vel, hold)

"""The paper's policy network for flying: a numpy forward pass over exported weights, so the
live bridge needs no torch. Trained by rl/reinforce.py or rl/ppo.py, which write the .npz file.

File format (.npz): arrays W0, b0, W1, b1, ... (layer i maps h_i -> h_{i+1} as h @ W + b, tanh
between layers, logits out) and `meta`, a JSON string: obs_scale (multiplied into the input),
n_actions, frame_radius_m and n_sensors of the training world, how it was trained.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gasswarm.controllers.batch_controller import BatchController
from gasswarm.core.batch import BatchCommand, BatchObservation
from gasswarm.core.calibration import Eq2Calibration
from gasswarm.core.rotation import ring_directions
from gasswarm.core.sensor_frame import SensorFrame
from gasswarm.core.vehicle_state import VehicleState

DEFAULT_POLICY = Path(__file__).resolve().parents[1] / "policies" / "default.npz"


class NumpyPolicy:
    def __init__(self, weights: list[tuple[np.ndarray, np.ndarray]], meta: dict) -> None:
        self.weights = weights
        self.meta = meta
        self.obs_scale = np.asarray(meta["obs_scale"], dtype=float)
        self.n_actions = int(meta["n_actions"])
        self.action_vectors = ring_directions(self.n_actions)  # Eq. 3, in the body frame

    @classmethod
    def load(cls, path: str | Path) -> "NumpyPolicy":
        try:
            data = np.load(str(path), allow_pickle=False)
        except (OSError, ValueError) as e:
            raise ValueError(f"cannot read policy file {path}: {e}") from None
        meta = json.loads(str(data["meta"]))
        layers = len([k for k in data.files if k.startswith("W")])
        return cls([(data[f"W{i}"], data[f"b{i}"]) for i in range(layers)], meta)

    def save(self, path: str | Path) -> None:
        arrays = {f"W{i}": w for i, (w, _) in enumerate(self.weights)}
        arrays.update({f"b{i}": b for i, (_, b) in enumerate(self.weights)})
        np.savez(str(path), meta=np.array(json.dumps(self.meta)), **arrays)

    def logits(self, obs: np.ndarray) -> np.ndarray:
        h = np.asarray(obs, dtype=np.float64) * self.obs_scale
        for i, (w, b) in enumerate(self.weights):
            h = h @ w + b
            if i < len(self.weights) - 1:
                h = np.tanh(h)
        return h

    def act(self, obs: np.ndarray, rng: np.random.Generator | None = None, mask: np.ndarray | None = None) -> np.ndarray:
        """Greedy action indices, or sampled from the softmax when `rng` is given. `mask` (..., N_A):
        the allowed actions (a safety shield's); the distribution is renormalised over them, and
        where none is allowed the index is N_A (stay)."""
        z = self.logits(obs)
        if mask is not None:
            z = np.where(mask, z, -np.inf)
            none = ~mask.any(axis=-1)
            z = np.where(none[..., None], 0.0, z)
        if rng is None:
            a = np.argmax(z, axis=-1)
        else:
            p = np.exp(z - z.max(axis=-1, keepdims=True))
            p /= p.sum(axis=-1, keepdims=True)
            u = rng.random(p.shape[:-1] + (1,))
            a = np.minimum((np.cumsum(p, axis=-1) < u).sum(axis=-1), self.n_actions - 1)
            if mask is not None:  # rounding at the cumsum's end must not pick a masked action
                a = np.where(np.take_along_axis(mask, a[..., None], -1)[..., 0], a, np.argmax(z, axis=-1))
        return a if mask is None else np.where(none, self.n_actions, a)


class PolicyController(BatchController):
    """The RL policy behind the Controller interface.

    The state is Eq. 5: sensor-to-source distances from each sensor's Eq. 2 calibration (the
    frame's own, or `calibration`), as differences to sensor 0, plus d_min and theta_min. A
    vehicle without a ranging sensor reports nothing in range (d_min = range, theta 0). The
    differences scale with the frame radius, so a frame of another size than the training one is
    rescaled; the policy acts in the body frame, rotated to NED by the vehicle's yaw. Without
    every sensor valid it holds (its input is every sensor's reading).
    """

    def __init__(self, policy: NumpyPolicy, calibration: Eq2Calibration, speed_mps: float = 1.0,
                 frame_radius_m: float | None = None) -> None:
        super().__init__()
        self.policy, self.calibration, self.speed_mps = policy, calibration, float(speed_mps)
        self.frame_radius_m = frame_radius_m
        self.ranging_max_m = float(policy.meta.get("ranging_max_m", 5.0))
        self._why = ""

    def _state(self, distances: np.ndarray, radius_m: float, d_min=None, theta=None) -> np.ndarray:
        scale = float(self.policy.meta.get("frame_radius_m", radius_m)) / max(radius_m, 1e-9)
        diffs = (distances[..., 1:] - distances[..., :1]) * scale
        shape = distances.shape[:-1]
        d_min = np.full(shape, self.ranging_max_m) if d_min is None else d_min
        theta = np.zeros(shape) if theta is None else theta
        seen = self.policy.meta.get("observation") or {}
        # a policy with a scan and neighbours' offsets: nothing in range (the live vehicle has
        # no ranging sensor; the bridge's separation layer keeps it off the others)
        beams, neighbours = int(seen.get("ranging_beams", 0)), int(seen.get("neighbours", 0))
        extra = [np.full(shape + (beams,), self.ranging_max_m), np.zeros(shape + (2 * neighbours,))]
        return np.concatenate([diffs, d_min[..., None], theta[..., None], *extra], axis=-1)

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        shape = obs.values.shape[:2]
        expected = int(self.policy.meta.get("n_sensors", obs.values.shape[-1]))
        if obs.values.shape[-1] != expected:
            self._why = f"policy needs {expected} sensors, the array has {obs.values.shape[-1]}: holding"
            return BatchCommand(np.zeros((*shape, 2)), np.ones(shape, dtype=bool))
        d = self.calibration.distance(obs.values) if obs.distances_m is None else obs.distances_m
        radius = float(np.linalg.norm(obs.basis_ned_m, axis=-1).max())
        a = self.policy.act(self._state(d, radius))
        body = self.policy.action_vectors[a] * self.speed_mps
        yaw = np.zeros(shape) if obs.yaw_rad is None else np.asarray(obs.yaw_rad, dtype=float)
        c, s_ = np.cos(yaw), np.sin(yaw)  # body (forward, right) -> (north, east)
        vel = np.stack([c * body[..., 0] - s_ * body[..., 1], s_ * body[..., 0] + c * body[..., 1]], axis=-1)
        hold = ~obs.valid.all(axis=-1)
        vel = np.where(hold[..., None], 0.0, vel)
        if shape == (1, 1):
            self._why = (f"policy needs all {expected} sensors valid: holding" if hold[0, 0]
                         else f"policy action {int(a[0, 0])}")
        return BatchCommand(vel, hold)

    def senses(self, frame: SensorFrame, state: VehicleState) -> bool:
        """Every sensor valid, as many as it was trained on: its input is every reading."""
        expected = int(self.policy.meta.get("n_sensors", frame.geometry.count))
        return frame.geometry.count == expected and bool(frame.valid.all())

    def describe(self) -> str:
        return self._why

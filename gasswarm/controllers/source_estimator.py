"""SourceEstimatorController: estimate where the source is from every reading taken along the
path, and fly there.

What a real drone has beyond one frame of readings: its own position (telemetry) and the
history of its readings. Each reading is turned into a sensor-to-source distance by the Eq. 2
calibration; all of them, taken at known positions along the path, pin the source down by
nonlinear least squares (range-only localisation):

    x_hat = argmin_x  sum_h  w_h (|p_h - x| - d_h)^2

with p_h the centroid of the valid sensors at tick h, d_h their mean distance and w_h their
count. Damped Gauss-Newton, warm-started from the last estimate and also from its mirror image
across the path (a straight path cannot tell a source from its reflection) and from the
vector-sum heading; the lowest cost wins. The vehicle flies to the estimate, arriving rather
than overshooting, and turning towards it is what breaks the mirror ambiguity.

Requires a calibrated, steady field (Eq. 2); it is the wrong tool for intermittent plumes.
One instance serves either one vehicle (`decide`, through BatchController) or one batch
(`decide_batch`). At the estimate for ARRIVED_TICKS ticks, a vehicle declares the source found.
"""

from __future__ import annotations

import numpy as np

from gasswarm.controllers.batch_controller import BatchController
from gasswarm.controllers.vector_sum import masked_vector_sum
from gasswarm.core.batch import BatchCommand, BatchObservation
from gasswarm.core.calibration import Eq2Calibration


DEFAULT_SPEED_MPS = 1.5  # the one default of each: config takes them from here
DEFAULT_ARRIVE_M = 0.2
ARRIVED_TICKS = 3  # at the estimate this many ticks in a row: the source is found


class SourceEstimatorController(BatchController):
    def __init__(self, calibration: Eq2Calibration, speed_mps: float = DEFAULT_SPEED_MPS, history: int = 400,
                 iterations: int = 6, damping: float = 1e-3, arrive_m: float = DEFAULT_ARRIVE_M,
                 approach_gain_per_s: float | None = None) -> None:
        super().__init__()
        if speed_mps <= 0 or history < 2 or iterations < 1:
            raise ValueError(f"need speed_mps > 0, history >= 2, iterations >= 1; got {speed_mps}, {history}, {iterations}")
        self.calibration = calibration
        self.speed_mps = float(speed_mps)
        self.history = int(history)
        self.iterations = int(iterations)
        self.damping = float(damping)
        self.arrive_m = float(arrive_m)
        # None: arrive in one tick (kinematic robots); a real vehicle with a velocity lag wants
        # a gentler approach, e.g. 1 /s
        self.approach_gain_per_s = approach_gain_per_s
        self.reset()

    def reset(self) -> None:
        super().reset()
        self._shape: tuple[int, int] | None = None
        self._arrived_ticks = 0
        self._why = "no usable reading yet"

    def _allocate(self, shape: tuple[int, int]) -> None:
        self._shape = shape
        self.hist_p = np.zeros((*shape, self.history, 2))
        self.hist_d = np.zeros((*shape, self.history))
        self.hist_w = np.zeros((*shape, self.history))
        self.count = 0
        self.estimate = np.zeros((*shape, 2))
        self.has_estimate = np.zeros(shape, dtype=bool)

    # ------------------------------------------------------------------ estimation
    def _filled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = min(self.count, self.history)
        return self.hist_p[..., :n, :], self.hist_d[..., :n], self.hist_w[..., :n]

    def _cost(self, x: np.ndarray) -> np.ndarray:
        p, d, w = self._filled()
        r = np.linalg.norm(p - x[..., None, :], axis=-1) - d
        return (w * r * r).sum(axis=-1)

    def _gauss_newton(self, x: np.ndarray) -> np.ndarray:
        """Damped Gauss-Newton on the 2-D source position, the 2 x 2 normal equations solved in
        closed form for every robot at once."""
        p, d, w = self._filled()
        for _ in range(self.iterations):
            dx = x[..., None, 0] - p[..., 0]
            dy = x[..., None, 1] - p[..., 1]
            dist = np.maximum(np.hypot(dx, dy), 1e-6)
            jx, jy, r = dx / dist, dy / dist, dist - d
            a00, a01, a11 = (w * jx * jx).sum(-1), (w * jx * jy).sum(-1), (w * jy * jy).sum(-1)
            g0, g1 = (w * jx * r).sum(-1), (w * jy * r).sum(-1)
            lam = self.damping * (a00 + a11) + 1e-9
            a00, a11 = a00 + lam, a11 + lam
            det = a00 * a11 - a01 * a01
            x = x - np.stack([(a11 * g0 - a01 * g1) / det, (a00 * g1 - a01 * g0) / det], axis=-1)
        return x

    def _mirror(self, x: np.ndarray) -> np.ndarray:
        """x reflected across the line from the oldest to the newest measurement point."""
        n = min(self.count, self.history)
        a = self.hist_p[..., (self.count - n) % self.history, :]
        b = self.hist_p[..., (self.count - 1) % self.history, :]
        u = b - a
        length = np.linalg.norm(u, axis=-1, keepdims=True)
        u = np.where(length > 1e-6, u / np.maximum(length, 1e-12), np.array([1.0, 0.0]))
        rel = x - a
        along = (rel * u).sum(axis=-1, keepdims=True) * u
        return a + 2 * along - rel

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        shape = obs.values.shape[:2]
        if self._shape != shape:
            self._allocate(shape)
        d = self.calibration.distance(obs.values) if obs.distances_m is None else np.nan_to_num(obs.distances_m, nan=-1.0)
        # a clipped reading (at or beyond the fit's ends) says little: leave it out
        w = obs.valid & (d > 1e-6) & (d < self.calibration.beta - 1e-6)
        n = w.sum(axis=-1)
        centroid = obs.pos_ne_m + (w[..., None] * obs.basis_ned_m).sum(axis=-2) / np.maximum(n, 1)[..., None]
        mean_d = (w * d).sum(axis=-1) / np.maximum(n, 1)
        slot = self.count % self.history
        self.hist_p[..., slot, :] = centroid
        self.hist_d[..., slot] = mean_d
        self.hist_w[..., slot] = n
        self.count += 1

        m, _ = masked_vector_sum(obs.values, obs.valid, obs.basis_ned_m)
        norm = np.linalg.norm(m, axis=-1, keepdims=True)
        heading = np.where(norm > 0, m / np.maximum(norm, 1e-12), np.array([1.0, 0.0]))
        from_heading = centroid + mean_d[..., None] * heading
        seen = self.hist_w.sum(axis=-1) > 0
        start = np.where(self.has_estimate[..., None], self.estimate, from_heading)
        candidates = [start, self._mirror(start), from_heading]
        fitted = [self._gauss_newton(c) for c in candidates]
        costs = np.stack([self._cost(x) for x in fitted])
        best = np.take_along_axis(np.stack(fitted), np.argmin(costs, axis=0)[None, ..., None], axis=0)[0]
        self.estimate = np.where(seen[..., None], best, self.estimate)
        self.has_estimate |= seen

        to = self.estimate - obs.pos_ne_m
        dist = np.linalg.norm(to, axis=-1)
        hold = ~self.has_estimate | (dist <= self.arrive_m)
        gain = 1.0 / obs.dt_s if self.approach_gain_per_s is None else self.approach_gain_per_s
        speed = np.minimum(self.speed_mps, gain * dist)  # arrive, don't overshoot
        vel = np.where(hold[..., None], 0.0, to / np.maximum(dist, 1e-12)[..., None] * speed[..., None])
        if shape == (1, 1):  # one vehicle: how long it has stood at its estimate, and why
            est = self.estimate[0, 0]
            at = bool(hold[0, 0] and self.has_estimate[0, 0])
            self._arrived_ticks = self._arrived_ticks + 1 if at else 0
            self._why = ("at the estimated source" if at else "no usable reading yet" if hold[0, 0]
                         else f"to estimate ({est[0]:.1f}, {est[1]:.1f})")
        return BatchCommand(vel, hold)

    def describe(self) -> str:
        return self._why

    def found(self) -> str:
        if self._arrived_ticks >= ARRIVED_TICKS:
            est = self.estimate[0, 0]
            return f"at the estimated source ({est[0]:.1f}, {est[1]:.1f})"
        return ""

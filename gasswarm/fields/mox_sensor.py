"""Metal-oxide (MOX) gas sensor dynamics: a first-order lag, faster rising than decaying, and
its inverse (what a vehicle runs on its readings to recover the exposure)."""

from __future__ import annotations

import math
from collections import deque

import numpy as np

# Figaro TGS2620 response and recovery time constants (s), as used in the reference.
TGS2620_RISE_S = 2.96
TGS2620_DECAY_S = 15.71


class MoxSensorModel:
    """dy/dt = (x - y) / tau with tau = tau_rise while x > y and tau_decay otherwise, plus
    additive N(0, noise_sigma) on the output. Works elementwise on any array shape; the state
    is created on first use. Exact discretisation: y += (x - y) (1 - exp(-dt / tau))."""

    def __init__(self, tau_rise_s: float = TGS2620_RISE_S, tau_decay_s: float = TGS2620_DECAY_S,
                 noise_sigma: float = 0.0, rng: np.random.Generator | None = None) -> None:
        if tau_rise_s <= 0 or tau_decay_s <= 0:
            raise ValueError(f"time constants must be > 0, got rise {tau_rise_s}, decay {tau_decay_s}")
        self.tau_rise_s, self.tau_decay_s = float(tau_rise_s), float(tau_decay_s)
        self.noise_sigma = float(noise_sigma)
        self.rng = rng if rng is not None else np.random.default_rng()
        self.state: np.ndarray | None = None

    def reset(self, initial=None) -> None:
        self.state = None if initial is None else np.array(initial, dtype=float)

    def update(self, exposure, dt_s: float) -> np.ndarray:
        """Advance by dt_s with the sensor exposed to `exposure`; returns the reading."""
        x = np.asarray(exposure, dtype=float)
        if self.state is None or self.state.shape != x.shape:
            self.state = np.zeros_like(x)
        tau = np.where(x > self.state, self.tau_rise_s, self.tau_decay_s)
        self.state = self.state + (x - self.state) * (1.0 - np.exp(-dt_s / tau))
        if self.noise_sigma > 0:
            return self.state + self.rng.normal(0.0, self.noise_sigma, size=x.shape)
        return self.state.copy()


DEFAULT_DECONVOLUTION_WINDOW_S = 2.0


class MoxDeconvolver:
    """MoxSensorModel inverted, as a vehicle can run it on its own readings: the exposure
    x = y + tau dy/dt (tau_rise while the reading rises, tau_decay while it falls), dy/dt the
    mean slope over the last `window_s`. A TGS2620 still reads high for seconds after the gas
    has gone, and a puff of a second reaches a third of its level: the inverse reads what the
    sensor met, when it met it (a free decay gives x = 0).

    The slope of noisy readings is noisy: rising, the estimate's noise is `noise_gain` times the
    readings' (2.9 at the 2 s default; falling, tau_decay's: 11.8), and it is about `lag_s`
    (window_s / 2) late. Until its readings span a whole window (the start, after a gap longer
    than one) it passes them on as read: a slope over a fraction of the window is the noise times
    tau_rise / dt (a false hit in one run of two at the simulator's first tick). A NaN (a sensor
    not valid) is NaN for a window. Elementwise on any array shape; `update` takes the reading's
    time, so ticks may come at any rate."""

    def __init__(self, tau_rise_s: float = TGS2620_RISE_S, tau_decay_s: float = TGS2620_DECAY_S,
                 window_s: float = DEFAULT_DECONVOLUTION_WINDOW_S) -> None:
        if not (tau_rise_s > 0 and tau_decay_s > 0 and window_s > 0):
            raise ValueError(f"time constants and window_s must be > 0 s, got rise {tau_rise_s}, decay "
                             f"{tau_decay_s}, window {window_s}")
        self.tau_rise_s, self.tau_decay_s, self.window_s = float(tau_rise_s), float(tau_decay_s), float(window_s)
        self.reset()

    @property
    def noise_gain(self) -> float:
        """The estimate's noise over the readings' while it rises (white noise): y + k (y - y0)
        with k = tau_rise / window_s has variance (1 + 2 k + 2 k^2) sigma^2."""
        k = self.tau_rise_s / self.window_s
        return math.sqrt(1.0 + 2.0 * k + 2.0 * k * k)

    @property
    def lag_s(self) -> float:
        """How late the estimate is: the slope is the mean over the window, centred this long ago."""
        return self.window_s / 2.0

    def reset(self) -> None:
        self._history: deque[tuple[float, np.ndarray]] = deque()
        self._unknown_until: np.ndarray | None = None  # per sensor: NaN in the window until then

    def update(self, reading, time_s: float) -> np.ndarray:
        """The exposure estimate for `reading` taken at `time_s` (s, any clock that only runs
        forwards: a step back, or a new shape, starts again)."""
        y = np.asarray(reading, dtype=float)
        h = self._history
        if h and (time_s < h[-1][0] or time_s - h[-1][0] > self.window_s or h[-1][1].shape != y.shape):
            h.clear()  # time ran back, a gap of more than a window, another array: start again
            self._unknown_until = None
        if self._unknown_until is None:
            self._unknown_until = np.full(y.shape, -np.inf)
        self._unknown_until = np.where(np.isfinite(y), self._unknown_until, time_s + self.window_s)
        h.append((float(time_s), y.copy()))
        while len(h) > 1 and h[1][0] <= time_s - self.window_s:
            h.popleft()  # the oldest kept is the last one at least a window old
        t0, y0 = h[0]
        if time_s - t0 < self.window_s - 1e-9:
            out = y.copy()
        else:
            slope = (y - y0) / (time_s - t0)
            out = np.maximum(y + np.where(slope > 0, self.tau_rise_s, self.tau_decay_s) * slope, 0.0)
        return np.where(time_s < self._unknown_until, np.nan, out)

"""Metal-oxide (MOX) gas sensor dynamics: a first-order lag, faster rising than decaying."""

from __future__ import annotations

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

"""SourceBelief: a Bayesian posterior over where the source is, on a grid, from detections.

In an intermittent plume a reading says little by its size; what it says is hit (above a
threshold) or no hit. The likelihood of a hit at position p for a source at s, in a wind
blowing along unit vector u (from the vehicle's anemometer):

    x = (p - s) . u   (downwind distance),  y = (p - s) x u  (crosswind)
    P(hit | s) = p_false + (p_max - p_false) exp(-y^2 / 2 w(x)^2)  for x > 0, w = w0 + x tan(spread)
    P(hit | s) = p_false + (p_max - p_false) exp(-(x^2 + y^2) / 2 w0^2)  upwind (x <= 0)

a cone opening downwind, as the time-averaged puff plume is; tan(spread) is the ratio of the
crosswind gusts to the mean wind, measured by the vehicle itself. Successive ticks are
correlated (a burst lasts seconds), so each reading enters with weight dt / correlation_s
(a tempered likelihood) rather than as an independent draw.

A hit says more than hit: its level. In the puff plume, in 1 and 2 m/s of wind, a hit's median
level falls as 1 / distance downwind (2,200 mg/m^3 at 1 m, 170 at 10 m, 64 at 30 m at 1 m/s)
and across the cone as its Gaussian, spread about that median by a factor of about e (the
model allows e^`level_sigma`, e^2 by default; `bench/puff_levels.py` measures it). The
source's strength is not known, so its scale `a` is left free: for a source at s, every hit's
level L_i implies

    a_i = log L_i + log(x+ + level_near_m) + min(y^2 / 2 w(x)^2, LEVEL_MAX_DROP)

and the hits' likelihood, a marginalised over a flat prior, is exp(-sum w_i (a_i - mean a)^2 /
2 level_sigma^2): a source where the levels rise as the robots close on it as they should.
With all three robots' levels at 10-25 m downwind of the source the cone alone took a place
there for the source (4 of 47 declarations more than 1 m out in the default setting, one 10.6 m).

Arrays are (E, R, G) for E episodes x R robots x G cells; one robot of one vehicle is (1, 1, G).
"""

from __future__ import annotations

import numpy as np

DEFAULT_CELL_M = 1.0
LEVEL_SIGMA = 2.0  # the spread of a hit's log-level the model allows (measured about its median: 0.8-1.2 past 3 m)
LEVEL_NEAR_M = 1.0  # the 1 / distance law's length at the source (the plume's: 0.3 m; 1 m, a cell, scored better)
LEVEL_MAX_DROP = 4.0  # the crosswind term's cap: a hit far off a cell's cone is the cone's to judge


class SourceBelief:
    def __init__(self, bounds_m: tuple[float, float, float, float], cell_m: float = DEFAULT_CELL_M,
                 p_max: float = 0.7, p_false: float = 0.02, width0_m: float = 0.5,
                 correlation_s: float = 2.0, level_sigma: float | None = LEVEL_SIGMA,
                 level_near_m: float = LEVEL_NEAR_M) -> None:
        n0, n1, e0, e1 = bounds_m
        if not (n0 < n1 and e0 < e1 and cell_m > 0):
            raise ValueError(f"bounds_m must be (north_min, north_max, east_min, east_max) with min < max and "
                             f"cell_m > 0, got {bounds_m}, {cell_m}")
        if not 0 < p_false < p_max < 1:
            raise ValueError(f"need 0 < p_false < p_max < 1, got {p_false}, {p_max}")
        gn = np.arange(n0 + cell_m / 2, n1, cell_m)
        ge = np.arange(e0 + cell_m / 2, e1, cell_m)
        n, e = np.meshgrid(gn, ge, indexing="ij")
        self.cells_ne_m = np.stack([n.ravel(), e.ravel()], axis=-1)  # (G, 2)
        self.grid_shape = n.shape
        self.bounds_m, self.cell_m = bounds_m, cell_m
        self.p_max, self.p_false, self.width0_m = p_max, p_false, width0_m
        self.correlation_s = correlation_s
        if level_sigma is not None and not level_sigma > 0 or not level_near_m > 0:
            raise ValueError(f"level_sigma must be > 0 (or None: hits only) and level_near_m > 0, got {level_sigma}, "
                             f"{level_near_m}")
        self.level_sigma, self.level_near_m = level_sigma, level_near_m
        self._log_hits: np.ndarray | None = None  # the cone's log-likelihood, summed
        self._a1 = self._a2 = self._aw = None  # the level term's sums: w a, w a^2 (..., G); w (..., 1)

    def reset(self, shape: tuple[int, ...]) -> None:
        g = len(self.cells_ne_m)
        self._log_hits = np.zeros((*shape, g))
        self._a1, self._a2, self._aw = np.zeros((*shape, g)), np.zeros((*shape, g)), np.zeros((*shape, 1))

    @property
    def log_post(self) -> np.ndarray | None:
        """The log posterior (..., G), up to a constant per robot (its largest is 0)."""
        if self._log_hits is None:
            return None
        lp = self._log_hits
        if self.level_sigma is not None:
            spread = self._a2 - self._a1 ** 2 / np.maximum(self._aw, 1e-12)
            lp = lp - spread / (2 * self.level_sigma ** 2)
        return lp - lp.max(axis=-1, keepdims=True)

    def hit_probability(self, pos_ne_m: np.ndarray, wind_dir_ne: np.ndarray, tan_spread: np.ndarray) -> np.ndarray:
        """P(hit | source in each cell) at positions (..., 2) in winds along (..., 2) -> (..., G)."""
        return self._hit_p(self._cone_r2(pos_ne_m, wind_dir_ne, tan_spread)[1])

    def _hit_p(self, r2: np.ndarray) -> np.ndarray:
        return self.p_false + (self.p_max - self.p_false) * np.exp(-0.5 * r2)

    def _cone_r2(self, pos_ne_m, wind_dir_ne, tan_spread) -> tuple[np.ndarray, np.ndarray]:
        """(x (..., G): each position's distance downwind of each cell, r2 (..., G): its squared
        distance off the cell's cone in cone widths)."""
        rel = pos_ne_m[..., None, :] - self.cells_ne_m
        u = wind_dir_ne[..., None, :]
        x = (rel * u).sum(axis=-1)
        y = rel[..., 0] * u[..., 1] - rel[..., 1] * u[..., 0]
        w = self.width0_m + np.clip(x, 0.0, None) * tan_spread[..., None]
        return x, np.where(x > 0, y * y / (w * w), (x * x + y * y) / self.width0_m ** 2)

    def update(self, pos_ne_m: np.ndarray, hit: np.ndarray, wind_dir_ne: np.ndarray, tan_spread: np.ndarray,
               dt_s: float, use: np.ndarray | None = None, level: np.ndarray | None = None) -> None:
        """Fold one reading per robot (hit (...) bool at pos (..., 2), its level (...) if known)
        into the posterior; `use` (...) bool leaves the others out."""
        x, r2 = self._cone_r2(pos_ne_m, wind_dir_ne, tan_spread)
        p = self._hit_p(r2)
        weight = min(dt_s / self.correlation_s, 1.0)
        ll = weight * np.where(hit[..., None], np.log(p), np.log1p(-p))
        if use is not None:
            ll = np.where(use[..., None], ll, 0.0)
        self._log_hits = self._log_hits + ll
        self._log_hits -= self._log_hits.max(axis=-1, keepdims=True)  # keep exp() in range
        if self.level_sigma is None or level is None:
            return
        counted = hit & np.isfinite(level) & (level > 0) & (True if use is None else use)
        if not counted.any():
            return
        a = np.log(np.where(counted, level, 1.0))[..., None] + np.log(np.clip(x, 0.0, None) + self.level_near_m) \
            + np.minimum(0.5 * r2, LEVEL_MAX_DROP)
        # unbounded: one glitching reading can move the estimate metres (4.6 m for a 1e6 among a
        # plume's hits), but a clamp at 3 level_sigma of each cell's mean so far left 3 of 9
        # ArduCopter SITL flights with no declaration in 150 s (none of 9 without it)
        take = counted[..., None]
        w = weight * take
        # where(), not a product: a robot left out may have a NaN position, and 0 x NaN is NaN
        self._a1 = self._a1 + np.where(take, w * a, 0.0)
        self._a2 = self._a2 + np.where(take, w * a * a, 0.0)
        self._aw = self._aw + w

    def posterior(self) -> np.ndarray:
        p = np.exp(self.log_post)
        return p / p.sum(axis=-1, keepdims=True)

    def mean_and_spread(self) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean (..., 2) and the root of its trace of covariance (..., ) in metres."""
        p = self.posterior()
        mean = p @ self.cells_ne_m
        var = (p * ((self.cells_ne_m ** 2).sum(-1))).sum(-1) - (mean ** 2).sum(-1)
        return mean, np.sqrt(np.clip(var, 0.0, None))

    def cell_index(self, pos_ne_m: np.ndarray) -> np.ndarray:
        """The flat index (...) of the cell each position (..., 2) lies in (clipped to the grid)."""
        n0, _, e0, _ = self.bounds_m
        i = np.clip(((pos_ne_m[..., 0] - n0) / self.cell_m).astype(int), 0, self.grid_shape[0] - 1)
        j = np.clip(((pos_ne_m[..., 1] - e0) / self.cell_m).astype(int), 0, self.grid_shape[1] - 1)
        return i * self.grid_shape[1] + j

    def local_mean(self, radius_cells: int = 1) -> np.ndarray:
        """(..., 2) the posterior mean over the (2 radius + 1)^2 cells around the mode: the
        likeliest place, finer than one cell."""
        k = np.argmax(self.log_post, axis=-1)
        h, w = self.grid_shape
        i0, j0 = k // w, k % w
        offs = np.arange(-radius_cells, radius_cells + 1)
        i = np.clip(i0[..., None, None] + offs[:, None], 0, h - 1)
        j = np.clip(j0[..., None, None] + offs[None, :], 0, w - 1)
        idx = (i * w + j).reshape(*k.shape, -1)
        lp = np.take_along_axis(self.log_post, idx, axis=-1)
        p = np.exp(lp - lp.max(axis=-1, keepdims=True))
        return (p[..., None] * self.cells_ne_m[idx]).sum(-2) / p.sum(-1)[..., None]


class WindEstimate:
    """The mean wind direction and the gustiness (crosswind std / mean speed) from a vehicle's
    anemometer, as exponential averages over `window_s`. (E, R) robots."""

    def __init__(self, window_s: float = 20.0, min_tan: float = 0.1, max_tan: float = 1.0) -> None:
        self.window_s, self.min_tan, self.max_tan = window_s, min_tan, max_tan
        self.mean: np.ndarray | None = None
        self.cross_var: np.ndarray | None = None

    def reset(self) -> None:
        self.mean = self.cross_var = None

    def update(self, wind_ne_mps: np.ndarray, dt_s: float) -> None:
        w = np.asarray(wind_ne_mps, dtype=float)
        if self.mean is None or self.mean.shape != w.shape:
            self.mean, self.cross_var = w.copy(), np.zeros(w.shape[:-1])
            return
        a = min(dt_s / self.window_s, 1.0)
        self.mean = (1 - a) * self.mean + a * w
        cross = self._cross(w - self.mean)
        self.cross_var = (1 - a) * self.cross_var + a * cross * cross

    def _cross(self, v: np.ndarray) -> np.ndarray:
        u = self.direction()
        return v[..., 0] * u[..., 1] - v[..., 1] * u[..., 0]

    def direction(self) -> np.ndarray:
        """Unit vectors (..., 2) the wind blows towards (north if there is none)."""
        norm = np.linalg.norm(self.mean, axis=-1, keepdims=True)
        return np.where(norm > 1e-6, self.mean / np.maximum(norm, 1e-12), np.array([1.0, 0.0]))

    def tan_spread(self) -> np.ndarray:
        speed = np.linalg.norm(self.mean, axis=-1)
        return np.clip(np.sqrt(self.cross_var) / np.maximum(speed, 1e-3), self.min_tan, self.max_tan)

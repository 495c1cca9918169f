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

Arrays are (E, R, G) for E episodes x R robots x G cells; one robot of one vehicle is (1, 1, G).
"""

from __future__ import annotations

import numpy as np

DEFAULT_CELL_M = 1.0


class SourceBelief:
    def __init__(self, bounds_m: tuple[float, float, float, float], cell_m: float = DEFAULT_CELL_M,
                 p_max: float = 0.7, p_false: float = 0.02, width0_m: float = 0.5,
                 correlation_s: float = 2.0) -> None:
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
        self.log_post: np.ndarray | None = None

    def reset(self, shape: tuple[int, ...]) -> None:
        self.log_post = np.zeros((*shape, len(self.cells_ne_m)))

    def hit_probability(self, pos_ne_m: np.ndarray, wind_dir_ne: np.ndarray, tan_spread: np.ndarray) -> np.ndarray:
        """P(hit | source in each cell) at positions (..., 2) in winds along (..., 2) -> (..., G)."""
        rel = pos_ne_m[..., None, :] - self.cells_ne_m
        u = wind_dir_ne[..., None, :]
        x = (rel * u).sum(axis=-1)
        y = rel[..., 0] * u[..., 1] - rel[..., 1] * u[..., 0]
        w = self.width0_m + np.clip(x, 0.0, None) * tan_spread[..., None]
        r2 = np.where(x > 0, y * y / (w * w), (x * x + y * y) / self.width0_m ** 2)
        return self.p_false + (self.p_max - self.p_false) * np.exp(-0.5 * r2)

    def update(self, pos_ne_m: np.ndarray, hit: np.ndarray, wind_dir_ne: np.ndarray, tan_spread: np.ndarray,
               dt_s: float, use: np.ndarray | None = None) -> None:
        """Fold one reading per robot (hit (...) bool at pos (..., 2)) into the posterior;
        `use` (...) bool leaves the others out."""
        p = self.hit_probability(pos_ne_m, wind_dir_ne, tan_spread)
        weight = min(dt_s / self.correlation_s, 1.0)
        ll = weight * np.where(hit[..., None], np.log(p), np.log1p(-p))
        if use is not None:
            ll = np.where(use[..., None], ll, 0.0)
        self.log_post = self.log_post + ll
        self.log_post -= self.log_post.max(axis=-1, keepdims=True)  # keep exp() in range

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

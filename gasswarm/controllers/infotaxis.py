"""InfotaxisController (Vergassola, Villermaux and Shraiman 2007, Nature 445): move where the
expected entropy of the source posterior falls most.

The posterior is a SourceBelief over a grid, fed with the robot's own hits, misses and the
hits' levels (and, with `share` on, with every reading its neighbours shared: the swarm
variant; a shared reading is a hit by the threshold alone, no MOX decay test). Each tick the
robot weighs `n_moves` headings and staying put. For a move to q, with P the posterior:

    E[S after] = P(source at q) * 0 + (1 - P(source at q)) * [P(hit at q) S(P | hit) + P(miss at q) S(P | miss)]

(a move that ends in the source's cell finds it: P(source at q) is that cell's mass). Needs the wind
(BatchObservation.wind_ne_mps) and a valid sensor: without either the robot holds.
"""

from __future__ import annotations

import numpy as np

from gasswarm.controllers.batch_controller import BatchController, HitDetector, hits, sensing
from gasswarm.controllers.source_belief import SourceBelief, WindEstimate
from gasswarm.core.batch import BatchCommand, BatchObservation
from gasswarm.core.rotation import ring_directions


def entropy(p: np.ndarray) -> np.ndarray:
    return -(p * np.log(np.clip(p, 1e-300, None))).sum(axis=-1)


class InfotaxisController(BatchController):
    def __init__(self, belief: SourceBelief, threshold: float, speed_mps: float = 1.0, n_moves: int = 8,
                 share: bool = False, mox_decay_s: float | None = None,
                 reading_lag_s: float = 0.0) -> None:
        super().__init__()
        if speed_mps <= 0 or n_moves < 3:
            raise ValueError(f"need speed_mps > 0 and n_moves >= 3, got {speed_mps}, {n_moves}")
        self.belief, self.threshold, self.speed_mps = belief, float(threshold), float(speed_mps)
        self.hit = HitDetector(threshold, mox_decay_s)
        if not reading_lag_s >= 0:
            raise ValueError(f"reading_lag_s must be >= 0 s, got {reading_lag_s}")
        # a slow sensor reports a puff after the robot has left it: its own readings are put
        # where it was this long ago (MOX: about half the rise time, when the rise is detected)
        self.reading_lag_s = float(reading_lag_s)
        self._past_pos: list[np.ndarray] = []
        self.moves = np.concatenate([ring_directions(n_moves), np.zeros((1, 2))])  # the last: stay
        self.share = self.listens = share
        self.wind = WindEstimate()
        self._shape = None

    def reset(self) -> None:
        super().reset()
        self.wind.reset()
        self.hit.reset()
        self._past_pos = []
        self._shape = None

    def observe(self, obs: BatchObservation) -> np.ndarray | None:
        """Fold this tick's readings (own, and shared ones when `share`) into the belief; the wind
        direction (E, R, 2), or None without an anemometer."""
        shape = obs.values.shape[:2]
        if self._shape != shape:
            self._shape = shape
            self.belief.reset(shape)
        if obs.wind_ne_mps is None:
            return None
        self.wind.update(obs.wind_ne_mps, obs.dt_s)
        u, tan = self.wind.direction(), self.wind.tan_spread()
        hit = self._hit_now = self.hit(obs)
        level = hits(obs, self.threshold)[0]
        self.belief.update(self._where_read(obs), hit, u, tan, obs.dt_s, use=sensing(obs), level=level)
        if self.share and obs.shared is not None:
            sh = obs.shared
            for j in range(sh.value.shape[2]):  # one heard robot at a time: (E, R) each
                self.belief.update(sh.pos_ne_m[:, :, j], sh.value[:, :, j] > self.threshold, u, tan, obs.dt_s,
                                   use=sh.fresh[:, :, j], level=sh.value[:, :, j])
        return u

    def _where_read(self, obs: BatchObservation) -> np.ndarray:
        """(E, R, 2) where the robots were reading_lag_s ago (their first position until then)."""
        if self.reading_lag_s == 0:
            return obs.pos_ne_m
        if self._past_pos and self._past_pos[-1].shape != obs.pos_ne_m.shape:
            self._past_pos = []
        self._past_pos.append(obs.pos_ne_m.copy())
        lag = int(round(self.reading_lag_s / obs.dt_s))
        del self._past_pos[:-(lag + 1)]
        return self._past_pos[0]

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        u = self.observe(obs)
        shape = obs.values.shape[:2]
        if u is None:
            return BatchCommand(np.zeros((*shape, 2)), np.ones(shape, dtype=bool))
        b = self.belief
        post = b.posterior()  # (E, R, G)
        step = self.speed_mps * obs.dt_s
        q = obs.pos_ne_m[..., None, :] + step * self.moves  # (E, R, M, 2)
        tan = self.wind.tan_spread()[..., None]
        p = b.hit_probability(q, np.broadcast_to(u[..., None, :], q.shape), np.broadcast_to(tan, q.shape[:-1]))
        w = min(obs.dt_s / b.correlation_s, 1.0)
        pw_hit, pw_miss = p ** w, (1 - p) ** w  # the tempered likelihoods the belief would apply
        post_m = post[..., None, :]
        hit_mass = (post_m * pw_hit).sum(-1, keepdims=True)
        miss_mass = (post_m * pw_miss).sum(-1, keepdims=True)
        p_hit = (post_m * p).sum(-1)
        s_hit = entropy(post_m * pw_hit / hit_mass)
        s_miss = entropy(post_m * pw_miss / miss_mass)
        p_found = np.take_along_axis(post, b.cell_index(q), axis=-1)  # the cell the move ends in
        expected = (1 - p_found) * (p_hit * s_hit + (1 - p_hit) * s_miss)
        best = np.argmin(expected, axis=-1)
        blind = ~sensing(obs)
        heading = np.where(blind[..., None], 0.0, self.moves[best])
        return BatchCommand(self.speed_mps * heading, blind)

    def describe(self) -> str:
        return "infotaxis"

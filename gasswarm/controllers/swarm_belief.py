"""SwarmBeliefController: gasswarm's own swarm method for intermittent plumes.

Every robot keeps its own SourceBelief and folds into it its own hits and misses (and the
hits' levels) and every reading its neighbours share (position and level, one
NAMED_VALUE_FLOAT each: nothing else crosses the network). Three robots sampling the plume at
once narrow the posterior three times as fast, and they sample it apart:

- each flies to the posterior mean, offset crosswind by its rank among the robots it can hear
  (left to right across the wind, `spacing_m` apart), the offset shrinking with the posterior's
  spread, so the swarm spans the plume as it closes in instead of bunching on one line;
- on a hit it surges upwind for `surge_s` (the plume is there now; the belief follows);
- once the posterior is tighter than `commit_m`, the robot nearest the likeliest place (the
  posterior mean around its mode, finer than a cell) circles it on a widening spiral (radius
  from 0.4 m, growing `spiral_growth_mps`, at most `max_spiral_m` and at most the posterior's
  spread): the estimate is good to a metre or so, the score wants half a metre, and a robot
  parked on an estimate gets no new evidence. The others wait `standoff_m` downwind of it, one
  either side: further out than the separation the robots keep (least_standoff_m), else they
  hold the finder off the place.

Speed falls as the target nears (arrive, do not overshoot). One vehicle (decide) declares the
source found when its posterior is tighter than `declare_m`, it is within `declare_m` of the
likeliest place and its reading there is a hit: in a puff plume a high level alone is no
proof (a burst 9 m downwind reads as high as the source's edge). Needs the wind
(BatchObservation.wind_ne_mps) and a valid sensor: without either the robot holds.
"""

from __future__ import annotations

import numpy as np

from gasswarm.controllers.batch_controller import sensing
from gasswarm.controllers.infotaxis import InfotaxisController
from gasswarm.controllers.source_belief import SourceBelief
from gasswarm.core.batch import BatchCommand, BatchObservation


STANDOFF_M = 3.5  # the waiting robots' distance from the likeliest place, unless the robots keep more apart
STANDOFF_PAST_KEEP_M = 0.5  # beyond the separation kept: the finder must come that near the place
# a peer further than this many stand-offs from the likeliest place is not one of those waiting there
WAITING_REACH_STANDOFFS = 3.0


def least_standoff_m(keep_apart_m: float | None) -> float:
    """The stand-off to fly at `keep_apart_m` between robots (None: no separation layer): the
    default, or further out if the robots waiting there, `keep_apart_m` from the finder, would
    hold it off the place (PX4's 4 m kept against the 3.5 m stand-off: arrival 56 and 60 % in
    the simulator, 82 % each at 4.5 m, 80-88 % at 5 m; two seeds of 50 runs)."""
    return STANDOFF_M if keep_apart_m is None else max(STANDOFF_M, keep_apart_m + STANDOFF_PAST_KEEP_M)


class SwarmBeliefController(InfotaxisController):
    def __init__(self, belief: SourceBelief, threshold: float, speed_mps: float = 1.0, spacing_m: float = 2.0,
                 surge_s: float = 1.0, commit_m: float = 1.5, approach_gain_per_s: float = 1.0,
                 spiral_growth_mps: float = 0.1, max_spiral_m: float = 2.0, declare_m: float = 0.7,
                 standoff_m: float = STANDOFF_M,
                 share: bool = True, mox_decay_s: float | None = None, reading_lag_s: float = 0.0) -> None:
        super().__init__(belief, threshold, speed_mps, share=share, mox_decay_s=mox_decay_s,
                         reading_lag_s=reading_lag_s)
        self.spacing_m, self.surge_s, self.commit_m = spacing_m, surge_s, commit_m
        self.listens = True  # the others' positions place it (its rank, the leader), whatever `share` says
        self.approach_gain_per_s = approach_gain_per_s
        self.spiral_growth_mps, self.max_spiral_m = spiral_growth_mps, max_spiral_m
        self.declare_m, self.standoff_m = declare_m, standoff_m
        self._found = ""
        self.declaring: np.ndarray | None = None  # (E, R) after a decide_batch: who would declare the source
        self.searching: np.ndarray | None = None  # (E, R) after a decide_batch: who circles the likeliest place
        self._since_hit: np.ndarray | None = None
        self._committed_s: np.ndarray | None = None
        self._phase: np.ndarray | None = None
        self._mode = ""

    def reset(self) -> None:
        super().reset()
        self._since_hit = self._committed_s = self._phase = self.declaring = self.searching = None
        self._found = ""

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        u = self.observe(obs)
        shape = obs.values.shape[:2]
        if u is None:
            self.declaring = self.searching = np.zeros(shape, dtype=bool)
            return BatchCommand(np.zeros((*shape, 2)), np.ones(shape, dtype=bool))
        if self._since_hit is None or self._since_hit.shape != shape:
            self._since_hit = np.full(shape, np.inf)
            self._committed_s, self._phase = np.zeros(shape), np.zeros(shape)
        hit = self._hit_now
        self._since_hit = np.where(hit, 0.0, self._since_hit + obs.dt_s)
        mean, spread = self.belief.mean_and_spread()
        cross = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        own_c = (obs.pos_ne_m * cross).sum(-1)
        rank = np.zeros(shape)
        n = np.ones(shape)
        if obs.shared is not None:
            # rank across the wind among the robots heard: a decentralised role, no assignment
            other_c = (obs.shared.pos_ne_m * cross[..., None, :]).sum(-1)  # (E, R, K)
            rank = (other_c < own_c[..., None]).sum(-1).astype(float)
            n = n + obs.shared.value.shape[-1]
        # apart while the posterior is wide (keeping the offset near the mean as well measured
        # better than dropping it there: 96 and 98 % against 90 and 88 %, default setting, two seeds)
        offset = (rank - (n - 1) / 2) * self.spacing_m * np.clip(spread / (2 * self.commit_m), 0.0, 1.0)
        committed = spread < self.commit_m
        self._committed_s = np.where(committed, self._committed_s + obs.dt_s, 0.0)
        place = self.belief.local_mean()
        # committed, the robot nearest the likeliest place searches it; the others wait
        # `standoff_m` downwind of it, either side (three robots cannot all circle one spot
        # with the bridge's separation layer keeping them metres apart)
        own_d = np.linalg.norm(place - obs.pos_ne_m, axis=-1)
        leader = np.ones(shape, dtype=bool)
        side = np.where(rank >= (n - 1) / 2, 1.0, -1.0)  # heard none: its rank among none
        if obs.shared is not None:
            peer_d = np.linalg.norm(obs.shared.pos_ne_m - place[..., None, :], axis=-1)
            peer_d = np.where(np.isfinite(peer_d), peer_d, np.inf)  # a peer at no known place is near nothing
            leader = own_d <= peer_d.min(axis=-1)
            # a waiting robot's side: its rank across the wind among the others that wait (the one
            # nearest the place, the searcher, left out, and any heard too far from the place to
            # be waiting: landed, or last heard elsewhere); ranked with the searcher, two of three
            # took the same side and stood 3 m apart, one so near the place that the separation
            # kept the searcher from the source (the walls setting as flown: 6 of its 12 misses).
            # The only one waiting: on its own side of the searcher
            searcher = np.arange(peer_d.shape[-1]) == np.argmin(peer_d, axis=-1)[..., None]
            waiters = ~searcher & (peer_d <= WAITING_REACH_STANDOFFS * self.standoff_m)
            wait_rank = ((other_c < own_c[..., None]) & waiters).sum(-1)
            waiting = 1 + waiters.sum(-1)
            searcher_c = np.where(searcher, other_c, 0.0).sum(-1)
            side = np.where(waiting > 1, np.where(wait_rank >= (waiting - 1) / 2, 1.0, -1.0),
                            np.where(own_c >= searcher_c, 1.0, -1.0))
        # never wider than the posterior: once it is tighter than declare_m the spiral passes
        # within declare_m of the place, where the robot may declare it (a spiral grown to 2 m
        # kept the live finders circling 1.5-2.5 m out for 40 s after they had been at the source)
        radius = np.minimum(np.minimum(0.4 + self.spiral_growth_mps * self._committed_s, self.max_spiral_m),
                            np.fmax(0.4, spread))  # a NaN spread: the smallest spiral, not a NaN one
        self._phase = self._phase + self.speed_mps * obs.dt_s / radius
        circle = radius[..., None] * np.stack([np.cos(self._phase), np.sin(self._phase)], axis=-1)
        wait = place + self.standoff_m * (0.8 * u + 0.6 * side[..., None] * cross)
        search = np.where(leader[..., None], place + circle, wait)
        target = np.where(committed[..., None], search, mean + offset[..., None] * cross)
        n0, n1, e0, e1 = self.belief.bounds_m  # never outside the search area, however many are heard
        target = np.stack([np.clip(target[..., 0], n0, n1), np.clip(target[..., 1], e0, e1)], axis=-1)
        self.target_ne_m = target
        to = target - obs.pos_ne_m
        dist = np.linalg.norm(to, axis=-1)
        speed = np.minimum(self.speed_mps, self.approach_gain_per_s * dist)
        heading = to / np.maximum(dist, 1e-9)[..., None]
        surging = (self._since_hit <= self.surge_s) & ~committed
        vel = np.where(surging[..., None], -u * self.speed_mps, heading * speed[..., None])
        blind = ~sensing(obs)
        vel = np.where(blind[..., None], 0.0, vel)
        # (E, R): where each robot would declare the source (decide() acts on the one vehicle's)
        self.declaring = (spread < self.declare_m) & hit & (own_d < self.declare_m)
        self.searching = committed & leader
        if self.declaring[0, 0]:
            self._found = f"at the likeliest place ({place[0, 0, 0]:.1f}, {place[0, 0, 1]:.1f}), posterior spread " \
                          f"{spread[0, 0]:.2f} m"
        self._mode = ("surging upwind" if surging[0, 0] else "to the posterior mean" if not committed[0, 0]
                      else "circling the likeliest place" if leader[0, 0] else "waiting at a stand-off")
        return BatchCommand(vel, blind)

    def describe(self) -> str:
        return self._mode

    def found(self) -> str:
        return self._found

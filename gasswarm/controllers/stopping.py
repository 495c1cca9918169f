"""Stopping rules a real vehicle can apply from its own data (it cannot know the true source)."""

from __future__ import annotations

import math

from gasswarm.controllers.base import Controller
from gasswarm.core.command import Command


class StoppingRule:
    """Decides when a search is over, from the mean sensor level alone.

    - source_found: the level has been >= `threshold` for `confirm_ticks` ticks in a row (a
      single noisy spike does not end a flight). `threshold=None` disables it.
    - no_progress: the best level seen has not risen by `min_gain_frac` (relative) for
      `no_progress_s` seconds. `no_progress_s=None` disables it.
    """

    def __init__(self, threshold: float | None = None, confirm_ticks: int = 3,
                 no_progress_s: float | None = None, min_gain_frac: float = 0.02) -> None:
        if confirm_ticks < 1:
            raise ValueError(f"confirm_ticks must be >= 1, got {confirm_ticks}")
        self.threshold = threshold
        self.confirm_ticks = confirm_ticks
        self.no_progress_s = no_progress_s
        self.min_gain_frac = min_gain_frac
        self.reset()

    def reset(self) -> None:
        self._above = 0
        self._best = -math.inf
        self._best_time_s: float | None = None

    def update(self, time_s: float, level: float) -> str | None:
        """Feed one tick's mean level; returns the outcome name when the search should end."""
        if not math.isfinite(level):
            return None
        if self.threshold is not None:
            self._above = self._above + 1 if level >= self.threshold else 0
            if self._above >= self.confirm_ticks:
                return "source_found"
        if self._best_time_s is None or level > self._best + self.min_gain_frac * abs(self._best):
            self._best, self._best_time_s = level, time_s
        elif self.no_progress_s is not None and time_s - self._best_time_s > self.no_progress_s:
            return "no_progress"
        return None


class UntilStoppingRule(Controller):
    """The one way a search ends by a StoppingRule on the frame's mean level: this wraps any
    controller, hands out its commands until the rule fires, then stops for good. Every other
    attribute (hear, decide_batch, ...) is the inner controller's."""

    def __init__(self, inner, rule: StoppingRule) -> None:
        self.inner, self.rule = inner, rule
        self._done = None
        self._last_time_s = float("-inf")

    def __getattr__(self, name):
        if name == "inner":  # not set yet (a copy or an unpickling being built): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)

    # Controller defines these two, so __getattr__ would not reach the inner controller's
    @property
    def listens(self) -> bool:
        return self.inner.listens

    def hear(self, peer_id, pos_ne_m, value) -> None:
        self.inner.hear(peer_id, pos_ne_m, value)

    def reset(self) -> None:
        self.inner.reset()
        self.rule.reset()
        self._done = None
        self._last_time_s = float("-inf")

    def decide(self, frame, state):
        return self._before(frame, state) or self.inner.decide(frame, state)

    def batch_key(self):
        """Wrapped alike: the rules apply one by one (each its own), the inner controllers together."""
        inner = self.inner.batch_key()
        return None if inner is None else (UntilStoppingRule, inner)

    def decide_group(self, controllers: list["UntilStoppingRule"], frames, states) -> list:
        """decide() of each: the rules first, then the inner controllers not stopped, together."""
        out: list = []
        for c, f, s in zip(controllers, frames, states):
            try:
                out.append(c._before(f, s))
            except Exception as e:  # noqa: BLE001 - its vehicle's to handle
                out.append(e)
        ask = [k for k, cmd in enumerate(out) if cmd is None]
        if ask:
            try:
                inner = controllers[ask[0]].inner.decide_group([controllers[k].inner for k in ask],
                                                               [frames[k] for k in ask], [states[k] for k in ask])
            except Exception as e:  # noqa: BLE001 - the rules have fired for this tick: not again
                inner = [e] * len(ask)
            for k, cmd in zip(ask, inner):
                out[k] = cmd
        return out

    def _before(self, frame, state) -> Command | None:
        """The rule's part of a tick: the stop once it has fired, or None (the inner decides)."""
        if frame.time_s < self._last_time_s:
            self.reset()  # time ran backwards: a new flight, as BatchController takes it
        self._last_time_s = frame.time_s
        if self._done is not None:
            return self._done
        # only frames the controller can steer by: with too few sensors it holds, not stops
        outcome = self.rule.update(frame.time_s, frame.mean_valid()) if self.inner.senses(frame, state) else None
        if outcome is not None:
            self._done = Command.stop(f"stopping rule: {outcome}", done=True, outcome=outcome)
            return self._done
        return None

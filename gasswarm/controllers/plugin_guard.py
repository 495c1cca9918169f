"""PluginGuard: a plugin's controller behind the contract's checks, as the bridge flies it.

A controller written outside gasswarm may raise, return something that is not a Command, a
velocity that is not two finite numbers, or take longer than a tick. The guard turns each into
what the runner already handles, named for the plugin: an exception (PluginFault) ends the
vehicle's flight in its safe state; a non-finite velocity holds the vehicle this tick; a slow
decide is noted (the bridge logs it once); one that blocks, the control loop's stall watchdog
catches, and `busy_s` tells it whose decide has not returned.
"""

from __future__ import annotations

import math
import time
from typing import Callable

from gasswarm.controllers.base import Controller
from gasswarm.core.command import Command


# the outcomes a plugin may end a seek with as they are; any other is prefixed "plugin:", so a
# plugin cannot end with one of the runner's own (mode_changed, link_lost, ...: a hand-over
# would leave its vehicle armed and uncommanded); the runner lands a vehicle on any other end
OUTCOMES = frozenset({"source_found", "no_progress"})


class PluginFault(RuntimeError):
    """A plugin broke the Controller contract (raised, or returned no Command)."""


class PluginGuard(Controller):
    def __init__(self, inner: Controller, label: str, slow_s: float = 0.1) -> None:
        self.inner, self.label, self.slow_s = inner, label, slow_s
        self.log: Callable[[str], None] | None = None  # the bridge's log, when it flies one
        self.worst_decide_s = 0.0
        self._since: float | None = None  # perf_counter at entry while inside decide
        self._warned = False

    @property
    def listens(self) -> bool:
        return bool(getattr(self.inner, "listens", False))

    def hear(self, peer_id, pos_ne_m, value) -> None:
        self._call("hear", self.inner.hear, peer_id, pos_ne_m, value)

    def reset(self) -> None:
        self._call("reset", self.inner.reset)

    def senses(self, frame, state) -> bool:
        return bool(self._call("senses", self.inner.senses, frame, state))

    def busy_s(self) -> float:
        """How long the plugin's decide has been running (0: not inside it)."""
        return 0.0 if self._since is None else time.perf_counter() - self._since

    def decide(self, frame, state) -> Command:
        self._since = time.perf_counter()
        try:
            cmd = self._call("decide", self.inner.decide, frame, state)
        finally:
            took_s, self._since = time.perf_counter() - self._since, None
        self.worst_decide_s = max(self.worst_decide_s, took_s)
        if took_s > self.slow_s and not self._warned and self.log is not None:
            self._warned = True
            self.log(f"{self.label}: decide took {took_s:.2f} s, longer than a control period ({self.slow_s:g} s): "
                     "every vehicle's decisions wait for it")
        if not isinstance(cmd, Command):
            raise PluginFault(f"{self.label}: decide returned {type(cmd).__name__} {cmd!r:.80}, not a Command")
        v = cmd.vel_ne_mps
        try:  # rebuilt of plain Python values: numpy scalars, Decimals, huge ints all checked here
            if len(v) != 2:
                raise ValueError("not two values")
            vn, ve = float(v[0]), float(v[1])
            hold, done, outcome, reason = bool(cmd.hold), bool(cmd.done), str(cmd.outcome), str(cmd.reason)
        except Exception:  # noqa: BLE001 - whatever the plugin put there
            raise PluginFault(f"{self.label}: decide returned vel_ne_mps={v!r:.80}: it must be (north, east) "
                              "in m/s") from None
        if done and outcome not in OUTCOMES:
            outcome = f"plugin:{outcome or 'done'}"
        if not (math.isfinite(vn) and math.isfinite(ve)) and not hold:
            return Command.stop(f"{self.label} returned a non-finite velocity {(vn, ve)}: holding")
        return Command((vn, ve), hold, done, outcome, reason)

    def _call(self, what: str, fn, *args):
        try:
            return fn(*args)
        except Exception as e:  # a plugin's bug: named, then the runner's safe state
            raise PluginFault(f"{self.label}: {what} raised {type(e).__name__}: {e}") from e


def guard_of(controller) -> PluginGuard | None:
    """The PluginGuard inside `controller` (under a stopping rule, say), or None: ours."""
    while not isinstance(controller, PluginGuard):
        controller = vars(controller).get("inner")
        if controller is None:
            return None
    return controller

"""ControlRate: whether the control loop keeps its rate for the swarm it flies. Every vehicle's
ticks run on one loop; past what the machine carries they come late, each vehicle then decides
less often than flight.control_rate_hz and its link streams the last command again (zero once
it is older than command_max_age_s: the vehicle stops and starts). bench/swarm_load.py measured
250 vehicles on one bridge at 2.7-3.8 decisions a second each, asked 10, while the setpoint rate
still read 10 Hz. The operator is told, once per episode, with the figure."""

from __future__ import annotations

import statistics
from typing import Callable

WINDOW_S = 5.0  # vehicle seconds a rate is judged over
SLOW_FRAC = 0.8  # the median gap between a vehicle's ticks longer than the period over this: behind
MIN_GAPS = 10  # a window is judged once it holds this many gaps (one slow vehicle: longer than WINDOW_S)


class ControlRate:
    """Judged by each vehicle's median gap between its consecutive ticks in a leg, and the
    median of those over the vehicles, at least WINDOW_S and MIN_GAPS at a time: a vehicle
    starting or ending its flight, a flight home, one vehicle's wait (PX4 entering OFFBOARD
    again, 1.5 s) leave it where the loop's pace is, and a vehicle ticking faster on its
    sensor frames counts once, as the others do."""

    def __init__(self, rate_hz: float, log: Callable[[str], None], speedup: float = 1.0) -> None:
        self.rate_hz, self.log, self.speedup = rate_hz, log, speedup
        self.behind = False  # the last window judged was behind
        self.worst_hz: float | None = None  # the slowest window's ticks a second per vehicle
        self._last: dict[str, float] = {}  # vehicle -> its last tick in this leg (vehicle s)
        self._gaps: dict[str, list[float]] = {}  # vehicle -> its gaps in this window
        self._count = 0
        self._start_s: float | None = None

    def begin(self, name: str) -> None:
        """A leg of `name` begins: its first tick follows no tick of its own."""
        self._last.pop(name, None)

    def tick(self, name: str, now: float) -> None:
        """A control tick of `name` at `now` (vehicle s)."""
        last = self._last.get(name)
        self._last[name] = now
        if last is not None and now >= last:
            self._gaps.setdefault(name, []).append(now - last)
            self._count += 1
        if self._start_s is None or now < self._start_s:
            self._start_s = now
        if now - self._start_s < WINDOW_S or self._count < MIN_GAPS:
            return
        gaps, n = self._gaps, len(self._gaps)
        self._gaps, self._count, self._start_s = {}, 0, now
        median_s = statistics.median(statistics.median(g) for g in gaps.values())
        per_vehicle_hz = 1.0 / median_s if median_s > 0 else float("inf")
        self.worst_hz = per_vehicle_hz if self.worst_hz is None else min(self.worst_hz, per_vehicle_hz)
        behind = per_vehicle_hz < SLOW_FRAC * self.rate_hz
        if behind and not self.behind:
            # a sped-up clock asks speedup times the work of each wall second: fewer vehicles, or less speed-up
            fewer = ("fewer vehicles per bridge" if self.speedup <= 1 else
                     f"fewer vehicles per bridge, or a lower autopilot.speedup (now {self.speedup:g}x)")
            self.log(f"CONTROL LOOP BEHIND: {n} vehicle{'s' if n != 1 else ''} tick {per_vehicle_hz:.1f} times a "
                     f"second each, flight.control_rate_hz asks {self.rate_hz:g}; their links repeat the last command, "
                     f"zero once it is stale. This machine carries {fewer}: measure with bench/swarm_load.py")
        elif self.behind and not behind:
            self.log(f"control loop back at {per_vehicle_hz:.1f} ticks a second a vehicle ({n} vehicles)")
        self.behind = behind

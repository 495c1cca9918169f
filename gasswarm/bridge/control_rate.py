"""ControlRate: whether the control loop keeps its rate for the swarm it flies. Every vehicle's
ticks run on one loop; past what the machine carries they come late, each vehicle then decides
less often than flight.control_rate_hz and its link streams the last command again (zero once
it is older than command_max_age_s: the vehicle stops and starts). bench/swarm_load.py measured
250 vehicles on one bridge at 2.7-3.5 decisions a second each, asked 10, while the setpoint rate
still read 10 Hz. The operator is told, once per episode, with the figure."""

from __future__ import annotations

from typing import Callable

WINDOW_S = 5.0  # vehicle seconds a rate is judged over
SLOW_FRAC = 0.8  # ticks below this fraction of the rate asked, for every vehicle flown: behind


class ControlRate:
    def __init__(self, rate_hz: float, log: Callable[[str], None]) -> None:
        self.rate_hz, self.log = rate_hz, log
        self.behind = False  # the last window was behind
        self.worst_hz: float | None = None  # the slowest window's ticks per vehicle per second
        self._start_s: float | None = None
        self._ticks = 0
        self._flying0 = 0

    def tick(self, now: float, flying: Callable[[], int]) -> None:
        """One vehicle's control tick at `now` (vehicle s); `flying`: how many vehicles the
        loop flies now (asked once a window)."""
        if self._start_s is None or now < self._start_s:
            self._start_s, self._ticks, self._flying0 = now, 0, flying()
        self._ticks += 1
        elapsed = now - self._start_s
        if elapsed < WINDOW_S:
            return
        n, n0 = flying(), self._flying0
        per_vehicle_hz = self._ticks / elapsed / max(n, 1)
        self._start_s, self._ticks, self._flying0 = now, 0, n
        if not n or n != n0:  # vehicles began or ended their flights meanwhile: no rate to judge
            return
        self.worst_hz = per_vehicle_hz if self.worst_hz is None else min(self.worst_hz, per_vehicle_hz)
        behind = per_vehicle_hz < SLOW_FRAC * self.rate_hz
        if behind and not self.behind:
            self.log(f"CONTROL LOOP BEHIND: {n} vehicle{'s' if n != 1 else ''} tick {per_vehicle_hz:.1f} times a second each, "
                     f"flight.control_rate_hz asks {self.rate_hz:g}; their links repeat the last command, zero "
                     "once it is stale. This machine carries fewer vehicles per bridge: measure with "
                     "bench/swarm_load.py")
        elif self.behind and not behind:
            self.log(f"control loop back at {per_vehicle_hz:.1f} ticks a second a vehicle ({n} vehicles)")
        self.behind = behind

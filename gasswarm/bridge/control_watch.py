"""The stall watchdog of the control loop, where every vehicle's decisions run.

A controller that blocks stops the loop's beat; the vehicle's own thread, waiting on its
controlled flight, sees the loop silent for flight.control_stall_s and gives the flight up
(ControlStalled): the vehicle then takes the safe action from that thread, over its link, which
runs on the I/O loop.
"""

from __future__ import annotations

import concurrent.futures

from gasswarm.bridge.link.loop_thread import LoopThread
from gasswarm.bridge.vehicle_run import VehicleRun
from gasswarm.core.clock import ScaledClock

CONTROL_BEAT_S = 0.1  # the control loop marks itself alive this often (vehicle seconds)


class ControlStalled(RuntimeError):
    """The control loop stopped running: a controller hangs (every vehicle's decisions wait)."""


class ControlWatch:
    def __init__(self, loop: LoopThread, clock: ScaledClock, stall_s: float, runs: list[VehicleRun] = ()) -> None:
        self.loop, self.clock, self.stall_s, self.runs = loop, clock, stall_s, runs
        self._alive_s = clock.now()
        loop.call_soon(self._beat)

    def _beat(self) -> None:
        """On the control loop: it is alive."""
        self._alive_s = self.clock.now()
        self.loop.call_later(self.clock.wall(CONTROL_BEAT_S), self._beat)

    def run(self, r: VehicleRun, flight):
        """Run one vehicle's controlled flight (a coroutine) on the control loop and wait for
        its result, watching the loop: silent for stall_s, the flight is given up."""
        future = self.loop.submit(flight)
        while True:
            try:
                return future.result(self.clock.wall(min(self.stall_s / 4, 1.0)))
            except concurrent.futures.TimeoutError:
                silent_s = self.clock.now() - self._alive_s
                if silent_s > self.stall_s:
                    r.abandoned = True
                    future.cancel()
                    raise ControlStalled(f"the control loop has not run for {silent_s:.1f} s "
                                         f"(control_stall_s = {self.stall_s:g}): {self.hung()}") from None

    def hung(self) -> str:
        """Which controller hangs: a plugin's guard knows how long its decide has been running."""
        busy = [(o.name, o.controller) for o in self.runs if getattr(o.controller, "busy_s", lambda: 0.0)() > 0]
        if not busy:
            return "a controller hangs"
        return "; ".join(f"{name}'s {ctl.label} has been in decide for {ctl.busy_s():.1f} s (wall)"
                         for name, ctl in busy)

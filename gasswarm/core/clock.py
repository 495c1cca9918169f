"""One time source shared by the bridge and the mock autopilot.

Simulation runs faster than real time by a speed-up factor; every wait, timeout and rate in
gasswarm is expressed in *vehicle* seconds and converted to wall time here, so a test that
passes at speed-up 10 means the same as one at speed-up 1.
"""

from __future__ import annotations

import threading
import time


class ScaledClock:
    """Monotonic clock running `speedup` times faster than the wall clock.

    `now()` is vehicle time in seconds since the clock was created. It must match the speed-up
    of the autopilot it talks to (the mock's `--speedup`, or SITL's SIM_SPEEDUP).
    """

    def __init__(self, speedup: float = 1.0) -> None:
        if not speedup > 0:
            raise ValueError(f"speedup must be > 0, got {speedup!r}")
        self.speedup = float(speedup)
        self._t0 = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._t0) * self.speedup

    def sleep(self, duration_s: float) -> None:
        if duration_s > 0:
            time.sleep(duration_s / self.speedup)

    def wait(self, event: threading.Event, timeout_s: float) -> bool:
        """Wait on a threading.Event for at most `timeout_s` vehicle seconds."""
        return event.wait(max(timeout_s, 0.0) / self.speedup)

    def wall(self, duration_s: float) -> float:
        """Wall-clock seconds that `duration_s` vehicle seconds take."""
        return duration_s / self.speedup

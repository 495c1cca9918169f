"""Refusals: what the relay turned away, counted by reason, and named in the log once per
sender per minute (a flood must not become a flood of log lines)."""

from __future__ import annotations

import time
from typing import Callable

LOG_EVERY_S = 60.0
MAX_NAMED = 256  # senders remembered for the once-a-minute rule; beyond, one line for the rest


class Refusals:
    def __init__(self, log: Callable[[str], None], wall_clock: Callable[[], float] = time.monotonic) -> None:
        self.log, self._wall = log, wall_clock
        self.counts: dict[str, int] = {}
        self._logged: dict[tuple[str, int], float] = {}
        self._unnamed = 0

    def refuse(self, sender: tuple[str, int], reason: str, what: str = "") -> None:
        self.counts[reason] = self.counts.get(reason, 0) + 1
        now = self._wall()
        last = self._logged.get(sender)
        if last is not None and now - last < LOG_EVERY_S:
            return
        if last is None and len(self._logged) >= MAX_NAMED:
            self._prune(now)
            if len(self._logged) >= MAX_NAMED:
                self._unnamed += 1
                if self._unnamed == 1:
                    self.log(f"GCS relay: refusing frames from more than {MAX_NAMED} senders; the rest go unnamed "
                             f"(counted in the summary)")
                return
        self._logged[sender] = now
        self.log(f"GCS relay: refused {what or 'a frame'} from {sender[0]}:{sender[1]}: {reason}")

    def _prune(self, now: float) -> None:
        for k in [k for k, t in self._logged.items() if now - t >= LOG_EVERY_S]:
            del self._logged[k]

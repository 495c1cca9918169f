"""Fault injection for the mock autopilot: what a radio link and an autopilot do to a bridge.

`LinkFaults` is the validated description (YAML `autopilot.faults`, or the mock's CLI flags);
`FaultyLink` sits between one mock vehicle and its socket and applies the per-message faults
in both directions (loss, latency and jitter, duplication, reordering, a timed link drop).
The timed vehicle faults (reboot, GPS loss) are applied by `MockAutopilot` through the
vehicle. All times are sim seconds on the mock's clock; a timed fault's `*_at_s` counts from
the moment that vehicle first armed, so "mid-flight" means the same whatever the start-up took.
"""

from __future__ import annotations

import heapq
import itertools
from typing import Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gasswarm.mavlink.dialect import mavlink

Percent = Field(0.0, ge=0, le=100)
REORDER_HOLD_MAX_S = 0.5  # a held-back message goes out after the next one, or after this long


class LinkFaults(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    seed: int = 0
    loss_pct: float = Percent  # each message, each direction
    latency_ms: float = Field(0.0, ge=0, le=10_000)  # one way
    jitter_ms: float = Field(0.0, ge=0, le=10_000)  # uniform extra delay; order is kept
    duplicate_pct: float = Percent
    reorder_pct: float = Percent  # a message is held back behind the next one
    link_drop_at_s: float | None = Field(None, ge=0)  # nothing passes either way for link_drop_s
    link_drop_s: float = Field(5.0, gt=0)
    reboot_at_s: float | None = Field(None, ge=0)  # the autopilot restarts, silent for reboot_s
    reboot_s: float = Field(3.0, gt=0)
    gps_loss_at_s: float | None = Field(None, ge=0)  # no position for gps_loss_s: EKF failsafe, land
    gps_loss_s: float = Field(5.0, gt=0)
    refuse_pct: float = Percent  # COMMAND_LONG/INT answered MAV_RESULT_TEMPORARILY_REJECTED
    ack_loss_pct: float = Percent  # a COMMAND_ACK never sent, the command itself carried out
    deny_commands: tuple[str, ...] = ()  # MAV_CMD names (e.g. COMPONENT_ARM_DISARM) always DENIED
    vehicles: tuple[int, ...] = ()  # sysids hit by the timed faults; empty: all of them

    @model_validator(mode="after")
    def _known_commands(self) -> "LinkFaults":
        self.denied_ids()
        return self

    def hits(self, sysid: int) -> bool:
        return not self.vehicles or sysid in self.vehicles

    def denied_ids(self) -> set[int]:
        ids = set()
        for name in self.deny_commands:
            key = name if name.startswith("MAV_CMD_") else f"MAV_CMD_{name}"
            if not hasattr(mavlink, key):
                raise ValueError(f"deny_commands: unknown command {name!r} (e.g. COMPONENT_ARM_DISARM, NAV_TAKEOFF)")
            ids.add(getattr(mavlink, key))
        return ids

    @property
    def per_message(self) -> bool:
        return any((self.loss_pct, self.latency_ms, self.jitter_ms, self.duplicate_pct, self.reorder_pct,
                    self.link_drop_at_s is not None))


class FaultyLink:
    """Both directions of one vehicle's link, through a delay queue flushed by the mock's loop."""

    def __init__(self, faults: LinkFaults, rng: np.random.Generator, send_raw: Callable[[bytes], None],
                 deliver: Callable[[object, float], None] | None) -> None:
        self.faults, self.rng = faults, rng
        self._out = send_raw
        self.deliver = deliver  # set after construction where the receiver needs this link first
        self._queue: list = []
        self._seq = itertools.count()
        self._last_release = {"out": 0.0, "in": 0.0}
        self._held: dict[str, tuple | None] = {"out": None, "in": None}
        self.down_until_s = -1.0
        self.stats = {"lost": 0, "duplicated": 0, "reordered": 0, "dropped_link": 0}

    def is_down(self, now_s: float) -> bool:
        return now_s < self.down_until_s

    def send(self, buf: bytes, now_s: float) -> None:
        """A message from the vehicle to the bridge."""
        self._offer("out", buf, now_s)

    def receive(self, msg, now_s: float) -> None:
        """A message from the bridge to the vehicle."""
        self._offer("in", msg, now_s)

    def _offer(self, direction: str, item, now_s: float) -> None:
        f = self.faults
        if self.is_down(now_s):
            self.stats["dropped_link"] += 1
            return
        if f.loss_pct and self.rng.uniform(0, 100) < f.loss_pct:
            self.stats["lost"] += 1
            return
        copies = 2 if f.duplicate_pct and self.rng.uniform(0, 100) < f.duplicate_pct else 1
        self.stats["duplicated"] += copies - 1
        delay = (f.latency_ms + (self.rng.uniform(0, f.jitter_ms) if f.jitter_ms else 0.0)) / 1000.0
        release = max(now_s + delay, self._last_release[direction])  # a radio keeps order
        self._last_release[direction] = release
        for _ in range(copies):
            if f.reorder_pct and self._held[direction] is None and self.rng.uniform(0, 100) < f.reorder_pct:
                self._held[direction] = (release + REORDER_HOLD_MAX_S, item)
                self.stats["reordered"] += 1
                continue
            self._push(release, direction, item)
            held = self._held[direction]
            if held is not None:  # the held message goes out right behind this one
                self._held[direction] = None
                self._push(release, direction, held[1])

    def _push(self, release: float, direction: str, item) -> None:
        heapq.heappush(self._queue, (release, next(self._seq), direction, item))

    def flush(self, now_s: float) -> None:
        for direction, held in self._held.items():
            if held is not None and held[0] <= now_s:
                self._held[direction] = None
                self._push(now_s, direction, held[1])
        while self._queue and self._queue[0][0] <= now_s:
            _, _, direction, item = heapq.heappop(self._queue)
            if direction == "out":
                self._out(item)
            else:
                self.deliver(item, now_s)

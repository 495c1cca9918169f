"""Validation of a gas-sensor array's CAN stream: which readings may be flown on, and counters
of everything that was wrong. Pure bookkeeping: times are passed in (vehicle seconds), so every
rule is testable with crafted frames and no bus.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gasswarm.can.protocol import BoardStatus, Measurement, Rejected

DEFAULT_STALE_S = 0.3  # a reading older than this is not flown on (the one default: config takes it)

COUNTERS = ("frames", "measurements", "status_frames", "unknown_id", "bad_dlc", "undecodable", "error_frame",
            "remote_frame", "unknown_sensor", "out_of_range", "fault", "warmup", "stuck", "sequence_gap",
            "duplicate", "stale", "bus_error", "board_lost", "board_fault")


@dataclass
class ChannelState:
    raw: float = float("nan")
    time_s: float = float("-inf")  # last frame
    change_s: float = float("-inf")  # last change of the raw value
    sequence: int | None = None
    flag: str = ""  # the last frame's own reason to be invalid ('' = fine)
    interval_s: float = float("nan")  # smoothed time between frames
    stale: bool = False
    stuck: bool = False


@dataclass(frozen=True)
class Snapshot:
    raw: np.ndarray  # (N,) latest raw reading per configured sensor (nan before the first)
    valid: np.ndarray  # (N,) bool
    age_s: np.ndarray  # (N,) since the last frame (inf before the first)
    rate_hz: np.ndarray  # (N,)
    reasons: tuple[str, ...]  # per sensor, '' when valid
    counters: dict = field(default_factory=dict)
    sequences: tuple = ()  # per sensor, the last sequence counter (None before the first)


class SensorValidator:
    def __init__(self, indices: list[int], raw_min: list[float], raw_max: list[float], stale_s: float = DEFAULT_STALE_S,
                 stuck_s: float | None = None, board_timeout_s: float | None = None) -> None:
        if len(set(indices)) != len(indices):
            raise ValueError(f"sensor indices must be unique, got {indices}")
        self.indices = list(indices)
        self.slot = {idx: k for k, idx in enumerate(self.indices)}
        self.raw_min, self.raw_max = list(raw_min), list(raw_max)
        self.stale_s, self.stuck_s, self.board_timeout_s = stale_s, stuck_s, board_timeout_s
        self.channels = [ChannelState() for _ in self.indices]
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.board: BoardStatus | None = None
        self.board_time_s = float("-inf")
        self.started_s: float | None = None
        self._board_lost = False

    # ------------------------------------------------------------------ inputs
    def on_decoded(self, now_s: float, decoded) -> None:
        """Feed one frame as GasArrayProtocol.decode() returned it (None = an id not ours)."""
        if self.started_s is None:
            self.started_s = now_s
        self.counters["frames"] += 1
        if decoded is None:
            self.counters["unknown_id"] += 1
        elif isinstance(decoded, Rejected):
            self.counters[decoded.reason] += 1
        elif isinstance(decoded, BoardStatus):
            self.counters["status_frames"] += 1
            self.board, self.board_time_s = decoded, now_s
            if decoded.state == "FAULT":
                self.counters["board_fault"] += 1
        else:
            self._on_measurement(now_s, decoded)

    def on_bus_error(self) -> None:
        self.counters["bus_error"] += 1

    def _on_measurement(self, now_s: float, m: Measurement) -> None:
        self.counters["measurements"] += 1
        k = self.slot.get(m.sensor_index)
        if k is None:
            self.counters["unknown_sensor"] += 1
            return
        ch = self.channels[k]
        if ch.sequence is not None:
            step = (m.sequence - ch.sequence) % 256
            if step == 0:
                self.counters["duplicate"] += 1
                return  # the same frame again: nothing new
            if step > 1:
                self.counters["sequence_gap"] += step - 1
        ch.sequence = m.sequence
        if np.isfinite(ch.time_s):
            dt = now_s - ch.time_s
            ch.interval_s = dt if not np.isfinite(ch.interval_s) else 0.9 * ch.interval_s + 0.1 * dt
        ch.time_s = now_s
        if m.raw != ch.raw:
            ch.raw, ch.change_s = float(m.raw), now_s
            ch.stuck = False
        if m.fault:
            ch.flag = "fault flag"
            self.counters["fault"] += 1
        elif m.warmup or m.heater_off:
            ch.flag = "warming up" if m.warmup else "heater off"
            self.counters["warmup"] += 1
        elif m.saturated or not self.raw_min[k] <= m.raw <= self.raw_max[k]:
            ch.flag = f"out of range (raw {m.raw})"
            self.counters["out_of_range"] += 1
        else:
            ch.flag = ""
        ch.stale = False

    # ------------------------------------------------------------------ output
    def snapshot(self, now_s: float) -> Snapshot:
        n = len(self.indices)
        raw, valid, age, rate = np.full(n, np.nan), np.zeros(n, bool), np.full(n, np.inf), np.zeros(n)
        reasons = []
        board_reason = self._board_reason(now_s)
        for k, ch in enumerate(self.channels):
            raw[k] = ch.raw
            age[k] = now_s - ch.time_s
            rate[k] = 1.0 / ch.interval_s if np.isfinite(ch.interval_s) and ch.interval_s > 0 else 0.0
            if not np.isfinite(ch.time_s):
                reason = "no data"
            elif age[k] > self.stale_s:
                if not ch.stale:
                    ch.stale = True
                    self.counters["stale"] += 1
                reason = f"stale ({age[k]:.2f} s)"
            elif ch.flag:
                reason = ch.flag
            elif self.stuck_s is not None and now_s - ch.change_s > self.stuck_s:
                if not ch.stuck:
                    ch.stuck = True
                    self.counters["stuck"] += 1
                reason = f"stuck ({now_s - ch.change_s:.1f} s unchanged)"
            else:
                reason = board_reason
            valid[k] = reason == ""
            reasons.append(reason)
        return Snapshot(raw, valid, age, rate, tuple(reasons), dict(self.counters),
                        tuple(ch.sequence for ch in self.channels))

    def _board_reason(self, now_s: float) -> str:
        if self.board is not None and self.board.state == "FAULT":
            return "board fault"
        if self.board_timeout_s is None or self.started_s is None:
            return ""
        last = self.board_time_s if np.isfinite(self.board_time_s) else self.started_s
        if now_s - last > self.board_timeout_s:
            if not self._board_lost:
                self._board_lost = True
                self.counters["board_lost"] += 1
            return "board heartbeat lost"
        self._board_lost = False
        return ""

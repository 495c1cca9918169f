"""SignatureCheck: MAVLink 2 signatures checked with the key of the system a frame claims to
come from (MAVLink's signing: SHA-256 of key + frame, 48 bits kept, a timestamp in 10 us units
since 2015 that must rise on each stream).

pymavlink's parser knows one key per link, so a bridge whose link carries its own vehicle and,
through a router, the swarm's others (each signed with its own key) rejected every peer
without a word. Here each sysid has its key (or one key for every sysid: a GCS's). And a
stream (link id, sysid, compid) is remembered only once its signature holds: pymavlink records
it first, so unsigned junk could grow its table without bound."""

from __future__ import annotations

import hashlib
import struct
import time
from typing import Callable

from gasswarm.mavlink.dialect import mavlink

SIGNATURE_LEN = 13  # link id (1), timestamp (6), signature (6)
EPOCH_2015_S = 1420070400
NEW_STREAM_SLACK = 6_000_000  # 10 us units: a new stream's timestamp may be up to 60 s behind ours
MAX_STREAMS = 4096  # only key holders make streams; a bound all the same

# why a frame was refused
UNSIGNED, BAD_SIGNATURE, REPLAYED, NO_KEY = "unsigned", "bad_signature", "replayed", "no_key"


def is_signed(msg) -> bool:
    return bool(msg.get_header().incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED)


class SignatureCheck:
    """`key_for(sysid)`: the key that system signs with, or None (its frames are refused)."""

    def __init__(self, key_for: Callable[[int], bytes | None], wall_clock: Callable[[], float] = time.time) -> None:
        self.key_for = key_for
        self._wall = wall_clock
        self._streams: dict[tuple[int, int, int], int] = {}
        self._latest = 0  # the newest timestamp seen on any good frame
        self.refused = {UNSIGNED: 0, BAD_SIGNATURE: 0, REPLAYED: 0, NO_KEY: 0}

    def check(self, msg) -> str | None:
        """None if `msg` (as parsed, its bytes whole) is signed by its sender's key with a fresh
        timestamp; else why not (one of UNSIGNED, BAD_SIGNATURE, REPLAYED, NO_KEY), counted."""
        why = self._why(msg)
        if why is not None:
            self.refused[why] += 1
        return why

    def _why(self, msg) -> str | None:
        if not is_signed(msg):
            return UNSIGNED
        buf = bytes(msg.get_msgbuf())
        if len(buf) < SIGNATURE_LEN + 12:
            return BAD_SIGNATURE
        key = self.key_for(msg.get_srcSystem())
        if key is None:
            return NO_KEY
        if hashlib.sha256(key + buf[:-6]).digest()[:6] != buf[-6:]:
            return BAD_SIGNATURE
        link_id = buf[-SIGNATURE_LEN]
        low, high = struct.unpack("<IH", buf[-12:-6])
        stamp = low | (high << 32)
        stream = (link_id, msg.get_srcSystem(), msg.get_srcComponent())
        last = self._streams.get(stream)
        if last is not None:
            if stamp <= last:
                return REPLAYED
        elif stamp + NEW_STREAM_SLACK < max(self._now(), self._latest):
            return REPLAYED  # a new stream from the past: a recording played back
        elif len(self._streams) >= MAX_STREAMS:
            self._streams.pop(next(iter(self._streams)))
        self._streams[stream] = stamp
        self._latest = max(self._latest, stamp)
        return None

    def _now(self) -> int:
        return int((max(self._wall(), EPOCH_2015_S) - EPOCH_2015_S) * 100_000)

    def counts(self) -> dict[str, int]:
        return dict(self.refused)

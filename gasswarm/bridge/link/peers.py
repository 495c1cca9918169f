"""PeerTable: the swarm's other vehicles as one link hears them (one bridge per drone: their
telemetry and shared readings through the router that joins the drones' links), and
PlausibleTrack, the check every position report passes, the vehicle's own too.

What is heard is not taken on trust:
- only the sysids the scenario names as peers count (`PeerPolicy`); any other is ignored and
  counted: 20 spoofed "landed" vehicles once pinned a vehicle at its spot, and a spoofed crowd
  pushed it past its speed limit;
- a report faster than a multicopter flies, or a jump no multicopter makes, is refused and
  counted (a peer "980 m away at 327 m/s" was dead-reckoned onto the vehicle);
- a peer whose reports stop is a disc around its last position, growing at the speed it may
  still be flying (the swarm's max_speed_mps, or its autopilot's own failsafe speed, or its
  last speed, whichever is most), and after its autopilot's horizon it is dropped with a
  warning: frozen at a dead-reckoned spot for ever, a PX4 peer was 9 m from where its RTL took it;
- a shared reading must be a finite, non-negative number from a known peer, at most one per
  READING_MIN_INTERVAL_S, and is used only while fresh and while its sender's position is.
With signing on the link, frames reach this table only once signed by the sender's own key
(link/telemetry.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from gasswarm.core.vehicle_state import VehicleState
from gasswarm.mavlink.flavours import ARDUPILOT, Flavour
from gasswarm.mavlink.shared_reading import SEEK_PERIOD_S, SEEK_STATES, SHARE_PERIOD_S

PLAUSIBLE_SPEED_MPS = 30.0  # no multicopter of a gas-sensing swarm flies faster
JUMP_MARGIN_M = 3.0  # GPS noise and a report's latency on top of that speed
TRACK_RESTART_S = 2.0  # no accepted report for this long: the next one starts a new track
REPORT_GRACE_S = 0.5  # a report this old is dead-reckoned by its velocity; older, the peer is silent
READING_MIN_INTERVAL_S = 0.4 * SHARE_PERIOD_S  # a peer shares every SHARE_PERIOD_S: faster is a flood
READING_MAX_AGE_S = 2.0  # a reading older than this is no longer news
SEEK_FORGET_PERIODS = 3  # a peer's "at the source" unheard for this many SEEK_PERIOD_S is forgotten


class PlausibleTrack:
    """The last accepted position of one vehicle, and whether the next report is one a
    multicopter could have flown to."""

    def __init__(self) -> None:
        self.pos_ne_m: np.ndarray | None = None
        self.time_s = -math.inf

    def accept(self, pos_ne_m: np.ndarray, vel_ne_mps: np.ndarray, now_s: float) -> bool:
        if float(np.hypot(*vel_ne_mps[:2])) > PLAUSIBLE_SPEED_MPS:
            return False
        dt = now_s - self.time_s
        if self.pos_ne_m is not None and dt <= TRACK_RESTART_S:
            if float(np.hypot(*(pos_ne_m[:2] - self.pos_ne_m))) > PLAUSIBLE_SPEED_MPS * max(dt, 0.0) + JUMP_MARGIN_M:
                return False
        self.pos_ne_m, self.time_s = np.asarray(pos_ne_m[:2], dtype=float).copy(), now_s
        return True


@dataclass(frozen=True)
class PeerView:
    """A peer as the separation layer sees it: where it is (its last report, dead-reckoned by at
    most REPORT_GRACE_S), whether a bridge flies it, and how far from there it may be."""

    state: VehicleState
    flown: bool
    radius_m: float = 0.0
    at_source: bool = False  # its bridge announced that its seek ended at the source (SEEK)
    found: bool = False  # ... that it found the source itself (not queued behind one that did)


class _Peer:
    def __init__(self) -> None:
        self.flavour: Flavour = ARDUPILOT
        self.armed = False
        self.mode = "?"
        self.flown = False
        self.state: VehicleState | None = None
        self.track = PlausibleTrack()
        self.reading: tuple[float, float] | None = None  # (level, when heard)
        self.reading_s = -math.inf
        self.at_source_s = -math.inf  # when its bridge last announced its seek ended at the source
        self.found_s = -math.inf  # ... that it found the source


class PeerTable:
    """`sysids`: the peers to hear; `speed_bound_mps`: the swarm's max_speed_mps. Times are the
    link's clock (vehicle seconds); `counters` is the link's LinkCounters."""

    def __init__(self, sysids: frozenset[int], speed_bound_mps: float, clock: Callable[[], float], counters,
                 log: Callable[[str], None], name: str) -> None:
        self.sysids = frozenset(sysids)
        self.speed_bound_mps = speed_bound_mps
        self._now, self.counters, self.log, self.name = clock, counters, log, name
        self._peers: dict[int, _Peer] = {}

    def _peer(self, sysid: int) -> _Peer:
        p = self._peers.get(sysid)
        if p is None:
            p = self._peers[sysid] = _Peer()
        return p

    def heartbeat(self, sysid: int, flavour: Flavour, armed: bool, mode: str) -> None:
        p = self._peer(sysid)
        p.flavour, p.armed, p.mode = flavour, armed, mode
        p.flown = armed and mode == flavour.velocity_mode

    def position(self, sysid: int, pos_ned_m: np.ndarray, vel_ned_mps: np.ndarray, alt_rel_m: float) -> bool:
        """A position report of a known peer (after its HEARTBEAT); False if refused."""
        p = self._peers.get(sysid)
        if p is None:  # no HEARTBEAT yet: not known to be an autopilot
            return False
        now = self._now()
        if not p.track.accept(pos_ned_m, vel_ned_mps, now):
            self.counters.implausible_position += 1
            return False
        p.state = VehicleState(now, pos_ned_m, vel_ned_mps, alt_rel_m, math.nan, p.armed, p.mode)
        return True

    def reading(self, sysid: int, level: float, trusted: bool = False) -> bool:
        """A shared gas reading; `trusted`: handed over in-process by a bridge that flies both
        vehicles (no network in between). False if refused."""
        now = self._now()
        if not (trusted or sysid in self.sysids) or not (math.isfinite(level) and level >= 0.0):
            self.counters.readings_refused += 1
            return False
        p = self._peer(sysid)
        if now - p.reading_s < READING_MIN_INTERVAL_S:
            self.counters.readings_refused += 1
            return False
        p.reading, p.reading_s = (float(level), now), now
        return True

    def seek_state(self, sysid: int, value: int, from_companion: bool = True) -> bool:
        """A peer's announced seek state (SEEK_STATES' values); False if refused (a stranger, a
        value no bridge sends, another component than its companion computer). It holds while
        announced: forgotten SEEK_FORGET_PERIODS after the last (flying home, it stops)."""
        if sysid not in self.sysids or value not in SEEK_STATES.values() or not from_companion:
            self.counters.readings_refused += 1
            return False
        p = self._peer(sysid)
        p.at_source_s = self._now()
        if value == SEEK_STATES["source_found"]:
            p.found_s = p.at_source_s
        return True

    def peers(self) -> dict[int, PeerView]:
        """Every peer with a position: a point while it reports, a growing disc once silent;
        dropped (with a warning) past its autopilot's horizon."""
        now = self._now()
        out = {}
        for sysid, p in list(self._peers.items()):
            s = p.state
            if s is None:
                continue
            at_source = now - p.at_source_s <= SEEK_FORGET_PERIODS * SEEK_PERIOD_S
            found = now - p.found_s <= SEEK_FORGET_PERIODS * SEEK_PERIOD_S
            age = now - s.time_s
            if age > p.flavour.silent_horizon_s + REPORT_GRACE_S:
                self.counters.peers_dropped += 1
                self.log(f"{self.name}: peer sysid {sysid} silent for {age:.1f} s, past the {p.flavour.name} "
                         f"horizon of {p.flavour.silent_horizon_s:g} s: dropped from the picture")
                p.state = None
                continue
            if not s.armed:  # on the ground: where it was
                out[sysid] = PeerView(s, p.flown, at_source=at_source, found=found)
                continue
            here = s.extrapolated(now, 0.0, max_s=REPORT_GRACE_S)
            speed = max(s.speed_h_mps, self.speed_bound_mps, p.flavour.silent_speed_mps)
            out[sysid] = PeerView(here, p.flown, speed * max(age - REPORT_GRACE_S, 0.0), at_source, found)
        return out

    def readings(self) -> dict[int, tuple[float, float]]:
        """sysid -> (level, when heard) for each fresh reading whose sender still reports."""
        now = self._now()
        return {sysid: p.reading for sysid, p in self._peers.items()
                if p.reading is not None and now - p.reading[1] <= READING_MAX_AGE_S
                and (p.state is None or now - p.state.time_s <= REPORT_GRACE_S)}

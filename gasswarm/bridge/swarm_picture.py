"""SwarmPicture: where every vehicle of the swarm is, as the bridge knows it from their shared
telemetry (one table for all control loops), who stands ahead of whom in a queue at the source,
and the closest two at the end. With one bridge per drone the others are the vehicles heard on
its link (their GLOBAL_POSITION_INT through the router that joins the drones' links)."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from gasswarm.bridge.link.peers import PeerView
from gasswarm.bridge.link_supervision import HEARTBEAT_LOST_S
from gasswarm.bridge.mission import AT_SOURCE, BEFORE_FLIGHT, FLOWN_BY_US, Phase
from gasswarm.bridge.vehicle_run import VehicleRun, level
from gasswarm.core.vehicle_state import VehicleState

POSITIONS_REUSE_S = 0.05  # s: shared positions this stale at most (0.25 m at 5 m/s: inside the 1 m buffer)
# a vehicle whose seek ends without progress was held off by another (done, or itself waiting)
# within the separation it keeps plus this, or farther while the separation layer acted on it in
# the last HELD_OFF_RECENT_S (a weaving approach under link latency)
HELD_OFF_MARGIN_M = 1.0
HELD_OFF_RECENT_S = 10.0


def peer_name(sysid: int) -> str:
    return f"sysid {sysid}"


class SwarmPicture:
    def __init__(self, runs: list[VehicleRun]) -> None:
        self.runs = runs  # the runner's list: vehicles added later are seen
        self._cache: tuple | None = None
        self._index: dict[str, int] = {}  # name -> its row in the cached picture
        self._rows: list[tuple[VehicleRun | None, PeerView | None]] = []  # each row's run, or its peer
        self._ours: set[int] = set()  # the sysids this bridge flies, as the cached picture was made
        self._done_at_source: set[str] = set()  # vehicles flown here at the source (VehicleRun.at_source)
        self._peer_at_source = False  # a peer's bridge announced its seek ended at the source
        self._tree: tuple = (cKDTree(np.zeros((0, 2))), np.zeros(0, dtype=int), np.zeros(0, dtype=int))

    def neighbours(self, r: VehicleRun, now: float, near_ne_m: np.ndarray | None = None,
                   reach_m: float = math.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every other vehicle's shared position now (local NED), in whatever phase it is,
        whether to give way to it (it is not seeking: landing, taking off, handed over), its
        sysid, and how far from that position it may be (a silent peer's disc, m). With
        `near_ne_m`: only those within `reach_m` of it horizontally (a disc whose edge is within
        it, one that cannot be placed), found in a KD-tree: at 250 vehicles every vehicle's
        envelope measuring all 249 others was most of the bridge's work."""
        names, positions, settled, ids, radii = self.positions(now)
        tree, placed, always = self._tree
        if near_ne_m is None or not math.isfinite(reach_m) or not np.all(np.isfinite(near_ne_m)):
            others = np.arange(len(names))
        else:
            found = placed[tree.query_ball_point(np.asarray(near_ne_m, dtype=float)[:2], reach_m)]
            others = np.union1d(found, always) if len(always) else np.sort(found)  # union1d: 2 % of a tick
        own = self._index.get(r.name)
        if own is not None:
            others = others[others != own]
        return positions[others], settled[others], ids[others], radii[others]

    def nearest_m(self, r: VehicleRun, now: float, near_ne_m: np.ndarray) -> float | None:
        """Horizontal distance from `near_ne_m` to the nearest other vehicle placed (a peer's
        disc aside); None if there is none."""
        self.positions(now)
        tree, placed, _ = self._tree
        own = self._index.get(r.name)
        if not len(placed) or not np.all(np.isfinite(near_ne_m)):
            return None
        dist, idx = tree.query(np.asarray(near_ne_m, dtype=float)[:2], k=min(2, len(placed)))
        for d, k in zip(np.atleast_1d(dist), np.atleast_1d(idx)):
            if k < len(placed) and placed[k] != own:
                return float(d)
        return None

    def positions(self, now: float) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Each vehicle's last report dead-reckoned by its age and link latency, in the air or on
        the ground (landed, disarmed, fallen: an obstacle to land beside, not on). One whose
        link is lost is not forgotten: it flies its last setpoint until its autopilot's setpoint
        timeout, so it is placed where that leaves it. A peer another bridge flies is a disc
        once its reports stop (link/peers.py). Shared by all control loops for
        POSITIONS_REUSE_S: recomputing it per loop per tick is O(N^2) and, at 50 vehicles, most
        of the bridge's CPU."""
        cached = self._cache
        if cached is not None and 0.0 <= now - cached[0] < POSITIONS_REUSE_S:
            return cached[1:]
        names, out, settled, ids, radii, rows = [], [], [], [], [], []
        for other in self.runs:
            link = other.link
            s = link.state()
            if s is not None:
                on_ground = not link.armed and link.seconds_since_heartbeat <= HEARTBEAT_LOST_S
                drift_s = 0.0 if on_ground else (link.flavour.setpoint_timeout_s if link.flavour else 3.0)
                names.append(other.name)
                out.append(s.pos_ned_m if on_ground else
                           s.extrapolated(now, link.latency_s, max_s=max(drift_s, 1.0)).pos_ned_m)
                settled.append(other.phase not in FLOWN_BY_US)  # flown by us: a peer
                ids.append(link.sysid)
                radii.append(0.0)
                rows.append((other, None))
        heard = self.heard_peers(set(ids))
        self._done_at_source = {o.name for o in self.runs if o.at_source and o.phase is not Phase.RETURNING}
        self._peer_at_source = any(p.at_source for p in heard.values())
        for sysid, peer in heard.items():
            names.append(peer_name(sysid))
            out.append(peer.state.pos_ned_m)
            settled.append(not peer.flown)  # a bridge flies it: a peer that keeps clear too
            ids.append(sysid)
            radii.append(peer.radius_m)
            rows.append((None, peer))
        positions, settled = np.array(out).reshape(-1, 3), np.array(settled, dtype=bool)
        ids, radii = np.array(ids, dtype=int), np.array(radii, dtype=float)
        self._cache = (now, names, positions, settled, ids, radii)
        self._index = {name: k for k, name in enumerate(names)}
        self._rows = rows
        self._ours = {o.link.sysid for o in self.runs}
        # the tree holds the points; a disc (a silent peer) or a position that cannot be placed
        # is everyone's neighbour (the envelope keeps clear of the one, leaves out the other)
        point = (radii == 0) & np.all(np.isfinite(positions), axis=1)
        placed = np.flatnonzero(point)
        self._tree = (cKDTree(positions[placed, :2].reshape(-1, 2)), placed, np.flatnonzero(~point))
        return names, positions, settled, ids, radii

    def heard_peers(self, flown_here: set[int]) -> dict[int, PeerView]:
        """Vehicles this bridge does not fly, heard on its links (one bridge per drone): the
        freshest report of each (the smallest disc)."""
        heard: dict[int, PeerView] = {}
        for other in self.runs:
            for sysid, peer in other.link.peers().items():
                if sysid not in flown_here and (sysid not in heard or peer.radius_m < heard[sysid].radius_m):
                    heard[sysid] = peer
        return dict(sorted(heard.items()))

    def held_off_by(self, r: VehicleRun, here: VehicleState, now: float, reach_m: float | None = None,
                    at_source_only: bool = False, finder_only: bool = False) -> str | None:
        """The vehicle that stands within the separation layer's reach of this one (or within
        `reach_m`) and further up the field (its reading now is higher), if any: one done with
        its seek (landed, hovering) or one waiting at a stand-off itself (a queue along the
        plume). `at_source_only`: only a vehicle this bridge flew that ended its seek at the
        source (found it, or queued there): neighbours that read alike out of the plume are not
        a queue. `finder_only`: only the vehicle that found it (ours, or a peer whose bridge
        announced source_found), not one queued behind it. Where they are is the cached
        picture's (positions(): dead-reckoned, at most POSITIONS_REUSE_S old)."""
        limits = r.envelope.limits
        if not limits.min_separation_m:
            return None
        keep = limits.min_separation_m + limits.separation_buffer_m
        recent = now - r.separation_acted_s <= HELD_OFF_RECENT_S
        reach = keep + (keep if recent else 0.0) + HELD_OFF_MARGIN_M if reach_m is None else reach_m
        # from the cached picture, every vehicle at once: each waiting vehicle asking every tick,
        # each asking every link for its state, was O(N^2) and 36 % of the bridge at 250
        names, positions, _, ids, radii = self.positions(now)
        gap = np.hypot(*(positions[:, :2] - np.asarray(here.pos_ne_m, dtype=float)[:2]).T)
        own = self._index.get(r.name)
        # ours first (the runner's order), then the peers by sysid: as the picture lists them
        for k in np.flatnonzero(gap <= reach + radii):
            if k == own:
                continue
            other, peer = self._rows[k]
            if other is not None:
                # it ended at the source (found it, or held off there itself), or it stands further
                # up the field (a higher reading now): ahead in the queue, not a vehicle that happens
                # to be near while both are lost. (Readings alone: on PX4 SIH the second of a queue,
                # 0.2 m off the narrow plume's axis 4.6 m from the source, read 51 against the
                # third's 57 at 10.2 m, and the third ended no_progress.)
                # (a finder flying home is no longer at the source: it is a peer passing by)
                at_source = (other.outcome == "source_found" if finder_only
                             else other.at_source if at_source_only else other.outcome in AT_SOURCE) \
                    and other.phase is not Phase.RETURNING
                ahead = at_source or (not (at_source_only or finder_only) and level(other) >= level(r))
                if other.phase not in BEFORE_FLIGHT and ahead and gap[k] <= reach:
                    return other.name
            # a vehicle another bridge flies: ahead if its bridge announced its seek ended at the
            # source, or (not at_source_only) if no bridge flies it any more (landed, hovering after
            # a hand-over); its readings are not heard
            elif ids[k] in self._ours:  # one of ours not placed yet, heard on another link: no peer
                continue
            elif at_source_only or finder_only:  # a placed peer only: a silent one's disc may be anywhere
                if (peer.found if finder_only else peer.at_source) and peer.radius_m == 0 and gap[k] <= reach:
                    return names[k]
            elif peer.at_source or not peer.flown:
                return names[k]
        return None

    def is_at_source(self, name: str) -> bool:
        """Whether the vehicle named (one of ours, or a peer `sysid N`) ended its seek at the
        source: a held-off vehicle queued behind it is at the source too."""
        for o in self.runs:
            if o.name == name:
                return o.at_source
        for sysid, peer in self.heard_peers({o.link.sysid for o in self.runs}).items():
            if peer_name(sysid) == name:
                return peer.at_source
        return False

    def source_found(self, r: VehicleRun, now: float) -> bool:
        """Another vehicle's seek ended at the source: one this bridge flew, or a peer whose
        bridge announced it (one bridge per drone). From the cached picture: asked every tick."""
        self.positions(now)
        return bool(self._done_at_source - {r.name}) or self._peer_at_source

    def final_separation(self) -> dict | None:
        """The closest two vehicles at the end, horizontally, from their last telemetry."""
        last = [(r.name, r.last_state) for r in self.runs if r.last_state is not None]
        if len(last) < 2:
            return None
        best = min(((float(np.linalg.norm(a.pos_ne_m - b.pos_ne_m)), na, nb)
                    for k, (na, a) in enumerate(last) for nb, b in last[k + 1:]), key=lambda x: x[0])
        return {"distance_m": round(best[0], 3), "vehicles": [best[1], best[2]]}

"""The swarm picture's KD-tree neighbours are exactly the vehicles a scan of all of them finds
within reach (hypothesis), discs and unplaceable positions always included; who holds a vehicle
off, from the picture, is who a scan of every vehicle names."""

import math
from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings, strategies as st

from gasswarm.bridge.mission import Phase
from gasswarm.bridge.swarm_picture import SwarmPicture
from gasswarm.core.vehicle_state import VehicleState


class _Link:
    def __init__(self, sysid: int, pos_ne_m) -> None:
        self.sysid, self.armed, self.seconds_since_heartbeat = sysid, False, 0.0  # on the ground: not extrapolated
        self.flavour, self.latency_s = None, 0.0
        self._state = VehicleState(0.0, np.array([*pos_ne_m, 0.0]), np.zeros(3), 0.0, 0.0, False, "GUIDED")

    def state(self):
        return self._state

    def peers(self):
        return {}


def picture_of(points) -> SwarmPicture:
    runs = [SimpleNamespace(name=f"v{i}", link=_Link(i + 1, p), phase=Phase.SEEKING, outcome="", last_level=None,
                            at_source=False)
            for i, p in enumerate(points)]
    return SwarmPicture(runs)


coords = st.floats(-60, 60, allow_nan=False)
near = st.floats(-8, 8, allow_nan=False)  # a crowd: every reach holds some, and some at its edge


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(coords, coords), min_size=1, max_size=40) | st.lists(st.tuples(near, near), min_size=2, max_size=12),
       st.integers(0, 39), st.floats(0.0, 30.0))
def test_tree_neighbours_are_the_scanned_ones(points, who, reach_m):
    who = who % len(points)
    pic = picture_of(points)
    me = pic.runs[who]
    here = np.asarray(points[who], dtype=float)
    pos, settled, ids, radii = pic.neighbours(me, 0.0, here, reach_m)
    all_pos, _, all_ids, _ = pic.neighbours(me, 0.0)
    d = np.hypot(*(all_pos[:, :2] - here).T)
    expected = set(all_ids[d <= reach_m].tolist())
    # none within reach missed; an extra only at the reach itself, to rounding (the tree
    # compares squared distances: 1e-176 squared is 0)
    got = set(ids.tolist())
    assert expected <= got and (who + 1) not in got
    assert all(d[all_ids.tolist().index(k)] <= reach_m + 1e-9 for k in got - expected)
    assert len(ids) == len(set(ids.tolist()))
    nearest = pic.nearest_m(me, 0.0, here)
    if len(all_pos):
        assert nearest is not None and abs(nearest - d.min()) < 1e-9
    else:
        assert nearest is None


def test_disc_and_unplaced_are_always_neighbours():
    """A silent peer's disc (another bridge's vehicle) may reach anywhere, and a position that
    cannot be placed is left to the envelope: both are every vehicle's neighbours."""
    from gasswarm.bridge.link.peers import PeerView

    pic = picture_of([(0.0, 0.0), (50.0, 0.0), (float("nan"), 0.0)])
    disc = PeerView(VehicleState(0.0, np.array([40.0, 0.0, 0.0]), np.zeros(3), 5.0, 0.0, True, "GUIDED"), True,
                    radius_m=6.0)
    pic.runs[1].link.peers = lambda: {9: disc}  # heard on one of its links, 40 m away
    pos, _, ids, radii = pic.neighbours(pic.runs[0], 0.0, np.zeros(2), 5.0)
    # the far one left out; the one that cannot be placed and the disc kept
    assert sorted(ids.tolist()) == [3, 9] and radii[ids.tolist().index(9)] == 6.0
    assert pic.nearest_m(pic.runs[0], 0.0, np.zeros(2)) == 50.0  # a disc is no placed vehicle


def _gap_m(a, b) -> float:
    # hypot, as the picture measures: a norm squares first, and 1e-225 m apart came out 0 m
    return math.hypot(*(np.asarray(a)[:2] - np.asarray(b)[:2]))


def scanned_held_off_by(pic: SwarmPicture, r, here_ne_m, reach_m, at_source_only, finder_only):
    """The rule as a scan of every vehicle, one link at a time (the picture's former O(N^2) way),
    then of every peer heard."""
    from gasswarm.bridge.mission import AT_SOURCE, BEFORE_FLIGHT
    from gasswarm.bridge.swarm_picture import peer_name
    from gasswarm.bridge.vehicle_run import level

    for other in pic.runs:
        if other is r:
            continue
        at_source = (other.outcome == "source_found" if finder_only
                     else other.at_source if at_source_only else other.outcome in AT_SOURCE) \
            and other.phase is not Phase.RETURNING
        ahead = at_source or (not (at_source_only or finder_only) and level(other) >= level(r))
        s = other.link.state()
        if s is not None and other.phase not in BEFORE_FLIGHT and ahead and \
                _gap_m(s.pos_ne_m, here_ne_m) <= reach_m:
            return other.name
    for sysid, peer in pic.heard_peers({o.link.sysid for o in pic.runs}).items():
        if at_source_only or finder_only:
            ahead, radius = (peer.found if finder_only else peer.at_source) and peer.radius_m == 0, 0.0
        else:
            ahead, radius = peer.at_source or not peer.flown, peer.radius_m
        if ahead and _gap_m(peer.state.pos_ne_m, here_ne_m) <= reach_m + radius:
            return peer_name(sysid)
    return None


vehicle = st.tuples(coords, coords, st.sampled_from(["", "source_found", "held_off", "no_progress"]), st.booleans(),
                    st.sampled_from([Phase.SEEKING, Phase.LANDED, Phase.RETURNING, Phase.WAITING, Phase.HOVERING]),
                    st.one_of(st.none(), st.floats(0.0, 10.0)))
# a peer another bridge flies, heard on one of our links: where, its disc, flown, at the source, found
peer = st.tuples(coords, coords, st.sampled_from([0.0, 0.0, 3.0, 12.0]), st.booleans(), st.booleans(), st.booleans())


@settings(max_examples=300, deadline=None)
@given(st.lists(vehicle, min_size=1, max_size=30), st.lists(peer, max_size=6), st.integers(0, 29),
       st.floats(0.0, 40.0), st.sampled_from([(False, False), (True, False), (False, True)]), st.booleans())
def test_held_off_by_from_the_picture_is_the_scan_of_every_vehicle(vehicles, peers, who, reach_m, flags, unplaced):
    """On the ground (positions not dead-reckoned, as the scan had them), ours and the peers."""
    from gasswarm.bridge.link.peers import PeerView

    pic = picture_of([(n, e) for n, e, *_ in vehicles])
    for run, (_, _, outcome, at_source, phase, last) in zip(pic.runs, vehicles):
        run.outcome, run.at_source, run.phase, run.last_level = outcome, at_source, phase, last
    heard = {100 + k: PeerView(VehicleState(0.0, np.array([n, e, 0.0]), np.zeros(3), 0.0, 0.0, False, "GUIDED"),
                               flown, radius_m=radius, at_source=at, found=found)
             for k, (n, e, radius, flown, at, found) in enumerate(peers)}
    me = pic.runs[who % len(vehicles)]
    if unplaced and me is not pic.runs[0]:  # one of ours with no position of its own yet, heard on another link
        pic.runs[0].link._state = None
        heard[1] = PeerView(VehicleState(0.0, np.array([*vehicles[0][:2], 0.0]), np.zeros(3), 0.0, 0.0, False,
                                         "GUIDED"), False)
    pic.runs[-1].link.peers = lambda: heard
    me.envelope = SimpleNamespace(limits=SimpleNamespace(min_separation_m=2.0, separation_buffer_m=1.0))
    me.separation_acted_s = -np.inf
    here = me.link.state()
    assert pic.held_off_by(me, here, 0.0, reach_m, *flags) == scanned_held_off_by(pic, me, here.pos_ne_m, reach_m,
                                                                                   *flags)


def test_one_of_ours_heard_on_another_link_before_its_own_position_is_no_peer_ahead():
    """A vehicle this bridge flies, not placed by its own link yet but heard on another's: the
    separation layer keeps clear of it (a peer row), but it holds no one off as a peer would."""
    from gasswarm.bridge.link.peers import PeerView

    pic = picture_of([(0.0, 0.0), (1.0, 0.0)])
    pic.runs[0].link._state = None
    heard = {1: PeerView(VehicleState(0.0, np.zeros(3), np.zeros(3), 0.0, 0.0, False, "GUIDED"), False)}
    pic.runs[1].link.peers = lambda: heard
    me = pic.runs[1]
    me.envelope = SimpleNamespace(limits=SimpleNamespace(min_separation_m=2.0, separation_buffer_m=1.0))
    me.separation_acted_s = -np.inf
    assert pic.positions(0.0)[0] == ["v1", "sysid 1"]
    assert pic.held_off_by(me, me.link.state(), 0.0, 5.0) is None

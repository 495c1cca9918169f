"""The swarm picture's KD-tree neighbours are exactly the vehicles a scan of all of them finds
within reach (hypothesis), discs and unplaceable positions always included."""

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


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(coords, coords), min_size=1, max_size=40), st.integers(0, 39), st.floats(0.0, 30.0))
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

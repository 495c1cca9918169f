"""Other vehicles heard on a link (one bridge per drone, links joined by a router): kept as
positions for the separation layer, and added to the swarm picture beside the bridge's own;
what is heard is not taken on trust (issue 23, findings 3 and 7)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gasswarm.bridge.link.peers import REPORT_GRACE_S
from gasswarm.bridge.safety_envelope import SafetyEnvelope
from gasswarm.bridge.swarm_picture import SwarmPicture
from gasswarm.core.envelope_limits import EnvelopeLimits
from gasswarm.core.geofence import CircleFence
from gasswarm.mavlink.dialect import mavlink
from gasswarm.mavlink.flavours import ARDUPILOT, PX4
from tests.bridge.link.helpers import GUIDED, OFFBOARD, feed, heartbeat, link_hearing, position

M = mavlink


def test_a_vehicle_heard_on_the_link_is_a_peer_with_its_position_and_whether_it_is_flown():
    link, _ = link_hearing()
    feed(link, 2, position(3.0, 4.0))  # no HEARTBEAT yet: not known to be a vehicle
    assert link.peers() == {}
    feed(link, 2, heartbeat(armed=True))
    feed(link, 2, position(3.0, 4.0))
    peer = link.peers()[2]
    assert peer.state.pos_ne_m == pytest.approx([3.0, 4.0], abs=0.01) and peer.state.armed and peer.flown
    assert peer.radius_m == 0.0
    feed(link, 2, heartbeat(armed=True, mode=5))  # LOITER: a pilot has it
    feed(link, 2, position(3.0, 4.0))
    assert link.peers()[2].flown is False
    assert link.state() is None  # its own vehicle's state is untouched


def test_gcs_heartbeats_and_the_bridges_own_sysid_are_not_peers():
    link, _ = link_hearing(peers=(2, 250))
    feed(link, 250, heartbeat(armed=False, kind=M.MAV_TYPE_GCS))  # a GCS, even with a peer's sysid
    feed(link, 250, position(1.0, 1.0))
    feed(link, 255, heartbeat(armed=True))  # another bridge (its GCS identity) through the router
    feed(link, 255, position(1.0, 1.0))
    assert link.peers() == {} and link.counters.unknown_peer == 0


def test_vehicles_the_scenario_does_not_name_are_ignored_and_counted():
    """Finding 3: any sysid that sent an autopilot HEARTBEAT became a peer; 20 spoofed landed
    ones 1.5 m away pushed the command to [10, 0, 0] against a 5 m/s limit."""
    link, clock = link_hearing(peers=(2,))
    for sysid in range(10, 30):
        feed(link, sysid, heartbeat(armed=False))
        feed(link, sysid, position(-1.5, 0.0))
    assert link.peers() == {}
    assert link.counters.unknown_peer == 20 and link.counters.foreign == 40


def run_of(link, phase="seeking"):
    return SimpleNamespace(name=link.name, link=link, phase=phase, outcome="", last_level=None, at_source=False)


def seeker_near_peer(armed: bool):
    """A seeking vehicle's link hearing peer 3 at NE (0, 1) m (armed: in the air), its run (keep
    3 m, the separation layer idle) and the picture."""
    link, clock = link_hearing()
    feed(link, 3, heartbeat(armed=armed))
    feed(link, 3, position(0.0, 1.0))
    me = run_of(link)
    me.envelope = SimpleNamespace(limits=SimpleNamespace(min_separation_m=2.0, separation_buffer_m=1.0))
    me.separation_acted_s = -math.inf
    return link, clock, me, SwarmPicture([me])


def test_a_report_faster_than_a_multicopter_or_a_jump_is_refused():
    """Finding 3: a peer reported 980 m away at 327 m/s was dead-reckoned onto the vehicle."""
    link, clock = link_hearing()
    feed(link, 2, heartbeat(armed=True))
    feed(link, 2, position(-980.0, 45.0, vn_mps=327.0))
    assert link.peers() == {} and link.counters.implausible_position == 1
    feed(link, 2, position(10.0, 0.0))
    clock.t += 0.1
    feed(link, 2, position(25.0, 0.0))  # 15 m in 0.1 s
    assert link.peers()[2].state.pos_ne_m == pytest.approx([10.0, 0.0], abs=0.01)
    assert link.counters.implausible_position == 2
    clock.t += 0.1
    feed(link, 2, position(10.3, 0.0))  # 3 m/s: a multicopter
    assert link.peers()[2].state.pos_ne_m == pytest.approx([10.3, 0.0], abs=0.01)


def test_a_spoofed_report_of_the_vehicle_itself_cannot_move_it():
    """Finding 3: a GLOBAL_POSITION_INT claiming the vehicle's own sysid and component moved its
    own position by 15 m; the fence layer then steered it wherever the sender chose."""
    link, clock = link_hearing()
    feed(link, 1, heartbeat(armed=True))
    feed(link, 1, position(0.0, 45.0, boot_ms=1000))
    clock.t += 0.1
    feed(link, 1, position(0.0, 60.0, boot_ms=1500))
    assert link.state().pos_ne_m == pytest.approx([0.0, 45.0], abs=0.05)
    assert link.counters.implausible_position == 1


def test_a_crowd_of_peers_cannot_push_the_vehicle_past_its_limits():
    """Finding 3 closed: 20 known peers (landed) 1.5 m away: the command stays within max_speed."""
    link, clock = link_hearing(peers=range(10, 30))
    for sysid in range(10, 30):
        feed(link, sysid, heartbeat(armed=False))
        feed(link, sysid, position(-1.5, 45.0))
    picture = SwarmPicture([run_of(link)])
    nb, gw, ids, radii = picture.neighbours(SimpleNamespace(name="alpha"), clock.now())
    assert len(nb) == 20
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=5.0, min_separation_m=2.0, fence=CircleFence((0.0, 0.0), 50.0)), 1)
    env.reset(np.zeros(3))
    v = env.apply(np.zeros(3), np.array([0.0, 45.0, -5.0]), 5.0, nb, 0.1, gw, ids, radii).vel_ned_mps
    assert np.hypot(*v[:2]) <= 1.0 + 1e-9  # one push, not twenty (before: [10, 0, 0])


@pytest.mark.parametrize("flavour", [ARDUPILOT, PX4])
def test_a_silent_peer_is_a_growing_disc_and_is_dropped_after_its_autopilot_s_horizon(flavour):
    """Finding 7: a PX4 peer last heard at 3 m/s was dead-reckoned 3 s, 9 m on, and kept there
    for ever, while PX4 stops following setpoints after 1 s."""
    logs = []
    link, clock = link_hearing(speed_bound_mps=3.0)
    link.peer_table.log = logs.append
    mode = GUIDED if flavour is ARDUPILOT else OFFBOARD
    feed(link, 3, heartbeat(armed=True, mode=mode, autopilot=flavour.autopilot))
    feed(link, 3, position(10.0, 0.0, vn_mps=2.0))
    picture = SwarmPicture([run_of(link)])
    names, pos, settled, ids, radii = picture.positions(clock.now())
    assert names == ["sysid 3"] and list(ids) == [3] and not settled[0] and radii[0] == 0.0
    speed = max(3.0, flavour.silent_speed_mps)  # the swarm's max_speed, or its failsafe's
    for silent_s in (1.0, 3.0, flavour.silent_horizon_s):
        clock.t = 100.0 + silent_s
        picture._cache = None
        _, pos, _, _, radii = picture.positions(clock.now())
        # where it was heard (dead-reckoned REPORT_GRACE_S), and a disc of where it may have got to
        assert pos[0][:2] == pytest.approx([10.0 + 2.0 * REPORT_GRACE_S, 0.0], abs=0.02)
        assert radii[0] == pytest.approx(speed * (silent_s - REPORT_GRACE_S))
    clock.t = 100.0 + flavour.silent_horizon_s + REPORT_GRACE_S + 0.1
    picture._cache = None
    names, *_ = picture.positions(clock.now())
    assert names == [] and link.counters.peers_dropped == 1
    assert any("silent" in m and "dropped" in m for m in logs)


def test_the_vehicles_around_a_silent_peer_keep_clear_of_its_disc():
    link, clock = link_hearing(speed_bound_mps=2.0)
    feed(link, 3, heartbeat(armed=True))
    feed(link, 3, position(10.0, 0.0))
    clock.t += 3.0  # 2.5 s silent past the grace: a 5 m disc
    nb, gw, ids, radii = SwarmPicture([run_of(link)]).neighbours(SimpleNamespace(name="alpha"), clock.now())
    assert radii[0] == pytest.approx(5.0)
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=2.0, min_separation_m=2.0, separation_buffer_m=1.0), 1)
    # 7 m from its last position: 2 m from the disc's edge, inside min_separation + buffer: no closing
    v = env.apply(np.array([2.0, 0.0, 0.0]), np.array([3.0, 0.0, -5.0]), 5.0, nb, 0.1, gw, ids, radii).vel_ned_mps
    assert v[0] <= 1e-9


def test_a_landed_peer_is_given_way_to_and_holds_off_a_vehicle_near_it():
    link, clock, me, picture = seeker_near_peer(armed=False)
    _, _, settled, _, _ = picture.positions(clock.now())
    assert settled[0]
    here = SimpleNamespace(pos_ne_m=np.array([0.0, 4.5]))
    assert picture.held_off_by(me, here, clock.now()) == "sysid 3"
    far = SimpleNamespace(pos_ne_m=np.array([0.0, 20.0]))
    assert picture.held_off_by(me, far, clock.now()) is None


def test_after_a_silence_a_report_starts_a_new_track():
    """TRACK_RESTART_S: a peer (or the vehicle itself) silent that long may be anywhere its
    reports say; its next report is taken as a new start, not refused as a jump."""
    from gasswarm.bridge.link.peers import TRACK_RESTART_S

    link, clock = link_hearing()
    feed(link, 2, heartbeat(armed=True))
    feed(link, 2, position(10.0, 0.0))
    clock.t += TRACK_RESTART_S - 0.1
    feed(link, 2, position(100.0, 0.0))  # 90 m in 1.9 s: refused
    assert link.peers()[2].state.pos_ne_m == pytest.approx([10.0, 0.0], abs=0.05)
    clock.t += 0.2  # past TRACK_RESTART_S since the last accepted report
    feed(link, 2, position(100.0, 0.0))
    assert link.peers()[2].state.pos_ne_m == pytest.approx([100.0, 0.0], abs=0.05)


def seek(value: int):
    return lambda tx: tx.named_value_int_encode(1000, b"SEEK", value)


def test_a_peer_whose_bridge_announced_it_ended_at_the_source_is_ahead_in_the_queue():
    """One bridge per drone: a peer still armed and flown (hovering at the source, landing) is
    ahead once its bridge says its seek ended there (NAMED_VALUE_INT SEEK from its companion
    computer); before, only a vehicle no bridge flew could be, and the queue ended timeout."""
    from gasswarm.mavlink.shared_reading import COMPANION_COMPID, SEEK_STATES

    link, clock, me, picture = seeker_near_peer(armed=True)
    here = SimpleNamespace(pos_ne_m=np.array([0.0, 4.5]))
    assert picture.held_off_by(me, here, clock.now()) is None and not picture.source_found(me, clock.now())
    feed(link, 9, seek(SEEK_STATES["source_found"]), COMPANION_COMPID)  # a stranger: refused
    feed(link, 3, seek(7), COMPANION_COMPID)  # a value no bridge sends: refused
    assert link.counters.readings_refused == 1 and not link.peers()[3].at_source  # the stranger: foreign
    feed(link, 3, seek(SEEK_STATES["source_found"]), 1)  # its autopilot (a script), not its bridge: refused
    assert link.counters.readings_refused == 2 and not link.peers()[3].at_source
    feed(link, 3, seek(SEEK_STATES["source_found"]), COMPANION_COMPID)
    clock.t += 0.1  # the picture is recomputed
    assert link.peers()[3].at_source
    assert picture.source_found(me, clock.now())
    assert picture.held_off_by(me, here, clock.now(), reach_m=4.0, at_source_only=True) == "sysid 3"
    # no longer announced (its bridge flies it home): forgotten after SEEK_FORGET_PERIODS
    from gasswarm.bridge.link.peers import SEEK_FORGET_PERIODS
    from gasswarm.mavlink.shared_reading import SEEK_PERIOD_S

    clock.t += SEEK_FORGET_PERIODS * SEEK_PERIOD_S
    feed(link, 3, position(0.0, 1.0))
    assert not link.peers()[3].at_source and not picture.source_found(me, clock.now())
    assert picture.held_off_by(me, here, clock.now(), reach_m=4.0, at_source_only=True) is None



def test_a_peer_queued_at_the_source_is_no_finder_to_wait_behind():
    """finder_only (a vehicle waiting by its own choice): a peer whose bridge announced held_off
    is at the source, but not the one that found it."""
    from gasswarm.mavlink.shared_reading import COMPANION_COMPID, SEEK_STATES

    link, clock, me, picture = seeker_near_peer(armed=True)
    here = SimpleNamespace(pos_ne_m=np.array([0.0, 4.5]))
    feed(link, 3, seek(SEEK_STATES["held_off"]), COMPANION_COMPID)
    clock.t += 0.1
    assert link.peers()[3].at_source and not link.peers()[3].found
    assert picture.held_off_by(me, here, clock.now(), reach_m=5.0, at_source_only=True) == "sysid 3"
    assert picture.held_off_by(me, here, clock.now(), reach_m=5.0, finder_only=True) is None
    feed(link, 3, seek(SEEK_STATES["source_found"]), COMPANION_COMPID)
    clock.t += 0.1
    assert picture.held_off_by(me, here, clock.now(), reach_m=5.0, finder_only=True) == "sysid 3"

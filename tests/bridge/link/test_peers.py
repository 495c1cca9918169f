"""Other vehicles heard on a link (one bridge per drone, links joined by a router): kept as
positions for the separation layer, and added to the swarm picture beside the bridge's own."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.swarm_picture import PEER_DRIFT_S, SwarmPicture
from gasswarm.core.clock import ScaledClock
from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.dialect import mavlink

M = mavlink
HOME = LocalFrame(-35.363261, 149.165230, 584.0)
GUIDED = 4  # ArduCopter custom_mode


class FakeClock(ScaledClock):
    def __init__(self):
        super().__init__(1.0)
        self.t = 100.0

    def now(self) -> float:
        return self.t


def link_hearing() -> tuple[MavlinkVehicle, FakeClock]:
    clock = FakeClock()
    return MavlinkVehicle("alpha", "udpin:127.0.0.1:0", 1, HOME, clock, log=lambda m: None), clock


def feed(link, sysid: int, msg_fn) -> None:
    tx, rx = M.MAVLink(None, srcSystem=sysid, srcComponent=1), M.MAVLink(None)
    (parsed,) = rx.parse_buffer(msg_fn(tx).pack(tx))
    link._on_message(parsed)


def heartbeat(armed: bool, mode: int = GUIDED, kind=M.MAV_TYPE_QUADROTOR):
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return lambda tx: tx.heartbeat_encode(kind, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, M.MAV_STATE_ACTIVE)


def position(north_m: float, east_m: float, vn_mps: float = 0.0):
    lat, lon, alt = HOME.to_geodetic(north_m, east_m, -5.0)
    return lambda tx: tx.global_position_int_encode(1000, int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 5000,
                                                    int(vn_mps * 100), 0, 0, 0)


def test_a_vehicle_heard_on_the_link_is_a_peer_with_its_position_and_whether_it_is_flown():
    link, _ = link_hearing()
    feed(link, 2, position(3.0, 4.0))  # no HEARTBEAT yet: not known to be a vehicle
    assert link.peers() == {}
    feed(link, 2, heartbeat(armed=True))
    feed(link, 2, position(3.0, 4.0))
    state, flown = link.peers()[2]
    assert state.pos_ne_m == pytest.approx([3.0, 4.0], abs=0.01) and state.armed and flown
    feed(link, 2, heartbeat(armed=True, mode=5))  # LOITER: a pilot has it
    feed(link, 2, position(3.0, 4.0))
    assert link.peers()[2][1] is False
    assert link.state() is None  # its own vehicle's state is untouched


def test_gcs_heartbeats_and_the_bridges_own_sysid_are_not_peers():
    link, _ = link_hearing()
    feed(link, 250, heartbeat(armed=False, kind=M.MAV_TYPE_GCS))
    feed(link, 250, position(1.0, 1.0))
    feed(link, 255, heartbeat(armed=True))
    feed(link, 255, position(1.0, 1.0))
    assert link.peers() == {}


def run_of(link, phase="seeking"):
    return SimpleNamespace(name=link.name, link=link, phase=phase, outcome="", last_level=None)


def test_the_picture_adds_peers_and_dead_reckons_a_stale_one_for_its_setpoint_timeout_only():
    link, clock = link_hearing()
    feed(link, 3, heartbeat(armed=True))
    feed(link, 3, position(10.0, 0.0, vn_mps=1.0))
    picture = SwarmPicture([run_of(link)])
    names, pos, settled, ids = picture.positions(clock.now())
    assert names == ["sysid 3"] and list(ids) == [3] and not settled[0]  # flown by its own bridge
    clock.t += 10.0  # its reports stopped: it flew on for PEER_DRIFT_S, then it stays there
    names, pos, _, _ = picture.positions(clock.now())
    assert pos[0][:2] == pytest.approx([10.0 + PEER_DRIFT_S, 0.0], abs=0.02)


def test_a_landed_peer_is_given_way_to_and_holds_off_a_vehicle_near_it():
    link, clock = link_hearing()
    feed(link, 3, heartbeat(armed=False))
    feed(link, 3, position(0.0, 1.0))
    me = run_of(link)
    me.envelope = SimpleNamespace(limits=SimpleNamespace(min_separation_m=2.0, separation_buffer_m=1.0))
    me.separation_acted_s = -math.inf
    picture = SwarmPicture([me])
    _, _, settled, _ = picture.positions(clock.now())
    assert settled[0]
    here = SimpleNamespace(pos_ne_m=np.array([0.0, 4.5]))
    assert picture.held_off_by(me, here, clock.now()) == "sysid 3"
    far = SimpleNamespace(pos_ne_m=np.array([0.0, 20.0]))
    assert picture.held_off_by(me, far, clock.now()) is None

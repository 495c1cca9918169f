"""A link that hears hand-made frames: its clock, and the frames an autopilot and its peers send."""

from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.settings import LinkSettings, PeerPolicy
from gasswarm.core.clock import ScaledClock
from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.dialect import mavlink

M = mavlink
HOME = LocalFrame(-35.363261, 149.165230, 584.0)
GUIDED = 4  # ArduCopter custom_mode
OFFBOARD = (6 << 16)  # PX4 custom_mode


class FakeClock(ScaledClock):
    def __init__(self):
        super().__init__(1.0)
        self.t = 100.0

    def now(self) -> float:
        return self.t


def link_hearing(peers=(2, 3), speed_bound_mps=5.0, **settings) -> tuple[MavlinkVehicle, FakeClock]:
    clock = FakeClock()
    policy = PeerPolicy(frozenset(peers), speed_bound_mps=speed_bound_mps)
    return MavlinkVehicle("alpha", "udpin:127.0.0.1:0", 1, HOME, clock, LinkSettings(peers=policy, **settings),
                          log=lambda m: None), clock


def feed(link, sysid: int, msg_fn, compid: int = 1) -> None:
    tx, rx = M.MAVLink(None, srcSystem=sysid, srcComponent=compid), M.MAVLink(None)
    (parsed,) = rx.parse_buffer(msg_fn(tx).pack(tx))
    link._on_message(parsed)


def heartbeat(armed: bool, mode: int = GUIDED, kind=M.MAV_TYPE_QUADROTOR, autopilot=M.MAV_AUTOPILOT_ARDUPILOTMEGA):
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return lambda tx: tx.heartbeat_encode(kind, autopilot, base, mode, M.MAV_STATE_ACTIVE)


def position(north_m: float, east_m: float, vn_mps: float = 0.0, boot_ms: int = 1000):
    lat, lon, alt = HOME.to_geodetic(north_m, east_m, -5.0)
    return lambda tx: tx.global_position_int_encode(boot_ms, int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 5000,
                                                    int(vn_mps * 100), 0, 0, 0)

"""Hand-made MAVLink frames and a settable wall clock, for the .tlog tests."""

from pymavlink import mavutil

M = mavutil.mavlink


def encoder(sysid: int):
    """A MAVLink 2 encoder that only packs (its file is never written)."""
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.WIRE_PROTOCOL_VERSION = "2.0"
    return mav


def heartbeat(mav, custom_mode: int = 0) -> bytes:
    return mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, custom_mode, 4).pack(mav)


def position(mav, boot_ms: int) -> bytes:
    return mav.global_position_int_encode(boot_ms, 473977420, 85455940, 493000, 5000, 10, 20, 0, 0).pack(mav)


class FakeWall:
    def __init__(self, t: float = 1_765_000_000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t

"""A vehicle's gas reading as it travels to the other drones: one MAVLink NAMED_VALUE_FLOAT
named "GAS", sent by the vehicle's companion computer (its sysid, MAV_COMP_ID_ONBOARD_COMPUTER),
so whoever hears it knows which vehicle's reading it is. A float32 and a name: that is all a
swarm method may share.

And how a vehicle's seek ended, once it ended at the source: NAMED_VALUE_INT "SEEK" from the
same companion computer, 1 held off at a stand-off there, 2 found it, every SEEK_PERIOD_S. With
one bridge per drone the others learn from it that a vehicle ahead of them is done, and end
their seeks at its stand-off, as the vehicles of one bridge do."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

GAS_NAME = "GAS"
COMPANION_COMPID = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER
SHARE_PERIOD_S = 0.5  # a vehicle shares its reading this often (vehicle s): the bridge and the turbulent world


SEEK_NAME = "SEEK"
SEEK_STATES = {"held_off": 1, "source_found": 2}  # a seek that ended at the source, as announced
SEEK_PERIOD_S = 1.0  # announced this often (vehicle s): a bridge that starts listening later hears it


def is_seek_state(msg) -> bool:
    name = msg.name if isinstance(msg.name, str) else msg.name.decode(errors="replace")
    return msg.get_type() == "NAMED_VALUE_INT" and name.rstrip("\x00") == SEEK_NAME


def encode_gas_reading(sysid: int, level: float, time_boot_ms: int) -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=COMPANION_COMPID)
    msg = mav.named_value_float_encode(int(time_boot_ms) & 0xFFFFFFFF, GAS_NAME.encode(), float(level))
    return bytes(msg.pack(mav))


def decode(buf: bytes):
    """The message in buf (one MAVLink frame), or None."""
    return mavlink2.MAVLink(None).decode(bytearray(buf))


def is_gas_reading(msg) -> bool:
    name = msg.name if isinstance(msg.name, str) else msg.name.decode(errors="replace")
    return msg.get_type() == "NAMED_VALUE_FLOAT" and name.rstrip("\x00") == GAS_NAME

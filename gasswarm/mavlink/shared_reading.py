"""A vehicle's gas reading as it travels to the other drones: one MAVLink NAMED_VALUE_FLOAT
named "GAS", sent by the vehicle's companion computer (its sysid, MAV_COMP_ID_ONBOARD_COMPUTER),
so whoever hears it knows which vehicle's reading it is. A float32 and a name: that is all a
swarm method may share."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

GAS_NAME = "GAS"
COMPANION_COMPID = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER
SHARE_PERIOD_S = 0.5  # a vehicle shares its reading this often (vehicle s): the bridge and the turbulent world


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

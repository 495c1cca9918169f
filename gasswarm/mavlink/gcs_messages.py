"""Which messages a ground station may send through the relay (bridge/gcs/relay.py): those a
GCS needs to take a vehicle over from the bridge, in groups the config turns on (`gcs.forward`). Everything else
is refused: parameters, missions, GPS injection, RC and manual control, setpoints (the bridge
streams the vehicle's setpoints through its envelope; a GCS takes the vehicle with a mode change
first), and anything addressed to no vehicle in particular (one datagram to every vehicle).
A mode change must be a plain custom-mode change (base_mode 1: no safety, arming or HIL flags;
ArduPilot takes base_mode 128 as its safety switch, which stops the motors) to one of the
vehicle's takeover modes (Flavour.takeover_modes); arm and disarm are never forced."""

from __future__ import annotations

from gasswarm.mavlink.dialect import M
from gasswarm.mavlink.flavours import Flavour

FORCE_ARM_DISARM = (21196.0, 2989.0)  # MAV_CMD_COMPONENT_ARM_DISARM param2: force disarm, force arm
GROUPS = ("mode", "land", "rtl", "arm", "disarm")
DEFAULT_GROUPS = ("mode", "land", "rtl")
COMMAND_GROUPS = {
    M.MAV_CMD_DO_SET_MODE: "mode",
    M.MAV_CMD_NAV_LAND: "land",
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: "rtl",
}
# a GCS's own housekeeping: taken as a sign of life of an admitted client, never forwarded
KEEPALIVE = ("HEARTBEAT",)
SETPOINTS = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET",
             "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "SET_ACTUATOR_CONTROL_TARGET")

# why a message was not forwarded
KEEP_ALIVE, NOT_ALLOWED, SETPOINT, BROADCAST = "keepalive", "message_type", "setpoint", "broadcast"
MODE_NOT_ALLOWED, FORCED = "mode_not_allowed", "forced"


def group_of(msg) -> str | None:
    """The forward group a message belongs to, or None."""
    kind = msg.get_type()
    if kind == "SET_MODE":
        return "mode"
    if kind in ("COMMAND_LONG", "COMMAND_INT"):
        if msg.command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            return "arm" if msg.param1 == 1 else "disarm" if msg.param1 == 0 else None
        return COMMAND_GROUPS.get(msg.command)
    return None


def target_of(msg) -> int | None:
    """The system a message addresses (SET_MODE: target_system; MANUAL_CONTROL: target), or None."""
    for field in ("target_system", "target"):
        if field in msg.get_fieldnames():
            return int(getattr(msg, field))
    return None


class MessagePolicy:
    def __init__(self, groups: tuple[str, ...] = DEFAULT_GROUPS) -> None:
        unknown = set(groups) - set(GROUPS)
        if unknown:
            raise ValueError(f"unknown forward groups {sorted(unknown)}; allowed: {', '.join(GROUPS)}")
        self.groups = frozenset(groups)

    def refuse(self, msg, flavour: Flavour | None = None) -> str | None:
        """None if the message may go to the vehicle it addresses (of `flavour`; None: not known
        yet, and no mode change passes); else why not."""
        kind = msg.get_type()
        if kind in KEEPALIVE:
            return KEEP_ALIVE
        if kind in SETPOINTS:
            return SETPOINT
        group = group_of(msg)
        if group not in self.groups:
            return NOT_ALLOWED
        if not target_of(msg):
            return BROADCAST
        if group == "mode" and not takeover_mode(msg, flavour):
            return MODE_NOT_ALLOWED
        if group in ("arm", "disarm") and msg.param2 in FORCE_ARM_DISARM:
            return FORCED
        return None


def takeover_mode(msg, flavour: Flavour | None) -> bool:
    """A SET_MODE or DO_SET_MODE that asks a plain custom mode, one of the flavour's takeover modes."""
    if flavour is None:
        return False
    flag = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if msg.get_type() == "SET_MODE":
        if msg.base_mode != flag:
            return False
        mode = flavour.mode_name(msg.custom_mode)
    else:
        if msg.param1 != flag:
            return False
        mode = flavour.mode_from_params(msg.param2, msg.param3)
    return mode in flavour.takeover_modes

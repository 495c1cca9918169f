"""Which messages a ground station may send through the relay (bridge/gcs/relay.py): those a
GCS needs to take a vehicle over from the bridge, in groups the config turns on (`gcs.forward`). Everything else
is refused: parameters, missions, GPS injection, RC and manual control, setpoints (the bridge
streams the vehicle's setpoints through its envelope; a GCS takes the vehicle with a mode change
first), and anything addressed to no vehicle in particular (one datagram to every vehicle)."""

from __future__ import annotations

from gasswarm.mavlink.dialect import mavlink

M = mavlink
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

    def refuse(self, msg) -> str | None:
        """None if the message may go to the vehicle it addresses; else why not."""
        kind = msg.get_type()
        if kind in KEEPALIVE:
            return KEEP_ALIVE
        if kind in SETPOINTS:
            return SETPOINT
        if group_of(msg) not in self.groups:
            return NOT_ALLOWED
        if not target_of(msg):
            return BROADCAST
        return None

"""The one place pymavlink is imported, so MAVLink 2 is selected before the dialect loads."""

import os

# pymavlink picks the wire protocol from this variable at import time (MAVLink 2 is needed
# for signing and for the extension fields of COMMAND_ACK and SYSTEM_TIME).
os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

MAV_RESULT_NAMES = {k: v.name for k, v in mavlink.enums["MAV_RESULT"].items()}
MAV_CMD_NAMES = {k: v.name for k, v in mavlink.enums["MAV_CMD"].items()}

# SET_POSITION_TARGET_LOCAL_NED type_mask: use vx, vy, vz; ignore position, acceleration, yaw,
# yaw rate (0x0DC7, checked against ArduCopter SITL, see shared/PROTOCOLS.md).
VELOCITY_TYPE_MASK = 0x0DC7


def result_name(result: int) -> str:
    return MAV_RESULT_NAMES.get(result, f"MAV_RESULT({result})")


def command_name(command: int) -> str:
    return MAV_CMD_NAMES.get(command, f"MAV_CMD({command})")


__all__ = ["mavutil", "mavlink", "VELOCITY_TYPE_MASK", "result_name", "command_name"]

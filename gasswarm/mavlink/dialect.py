"""The one place pymavlink is imported, so MAVLink 2 is selected before the dialect loads."""

import os

# pymavlink picks the wire protocol from this variable at import time (MAVLink 2 is needed
# for signing and for the extension fields of COMMAND_ACK and SYSTEM_TIME).
os.environ.setdefault("MAVLINK20", "1")

import functools  # noqa: E402
import sys  # noqa: E402

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

# pymavlink print()s link events ("EOF on TCP socket", "Attempting reconnect") to stdout, which
# would corrupt `gasswarm fly --json`: send them to stderr (a module global shadows the builtin)
mavutil.print = functools.partial(print, file=sys.stderr)

M = mavlink  # the short name the modules use for the dialect's constants

MAV_RESULT_NAMES = {k: v.name for k, v in mavlink.enums["MAV_RESULT"].items()}
MAV_CMD_NAMES = {k: v.name for k, v in mavlink.enums["MAV_CMD"].items()}

# SET_POSITION_TARGET_LOCAL_NED type_mask: use vx, vy, vz and yaw rate; ignore position,
# acceleration and yaw (0x05C7). The bridge sends yaw rate 0: hold the heading. Ignoring yaw
# rate too (0x0DC7, checked against ArduCopter SITL, shared/PROTOCOLS.md) leaves the heading to
# the autopilot: ArduCopter then turns the nose along the track (WP_YAW_BEHAVIOR), turning the
# body-fixed sensor ring with it at every change of course, while PX4 holds it.
VELOCITY_TYPE_MASK = 0x05C7
VELOCITY_ONLY_TYPE_MASK = 0x0DC7


def signing_key(key_hex: str | None = None, passphrase: str | None = None) -> bytes:
    """The 32-byte secret: given as 64 hex digits, or the SHA-256 of a passphrase (as MAVProxy's
    `signing setup PASSPHRASE` derives it)."""
    if key_hex is not None:
        key = bytes.fromhex(key_hex)
        if len(key) != 32:
            raise ValueError(f"a signing key is 32 bytes (64 hex digits), got {len(key)} bytes")
        return key
    if passphrase:
        import hashlib

        return hashlib.sha256(passphrase.encode()).digest()
    raise ValueError("a signing key needs key_hex or passphrase")


def enable_signing(mav, key: bytes, on_unsigned=None, link_id: int = 0) -> None:
    """pymavlink's `mavfile.setup_signing` for a bare MAVLink object (the mock's parsers and
    encoders have no mavfile): sign what `mav` sends, reject unsigned or wrongly signed input;
    `on_unsigned(mav, msg_id)` is told of each rejected unsigned message and must return False."""
    from types import SimpleNamespace

    mavutil.mavfile.setup_signing(SimpleNamespace(mav=mav), key, sign_outgoing=True,
                                  allow_unsigned_callback=on_unsigned, link_id=link_id)


def result_name(result: int) -> str:
    return MAV_RESULT_NAMES.get(result, f"MAV_RESULT({result})")


def command_name(command: int) -> str:
    return MAV_CMD_NAMES.get(command, f"MAV_CMD({command})")


__all__ = ["mavutil", "mavlink", "M", "VELOCITY_TYPE_MASK", "VELOCITY_ONLY_TYPE_MASK", "result_name", "command_name", "signing_key",
           "enable_signing"]

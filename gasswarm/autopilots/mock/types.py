"""The mock vehicle's parameters, its setpoint and its statistics, and the MAVLink tables its
parts share (what it streams, the type_mask bits and frames it honours)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gasswarm.core.rotation import yaw_matrix
from gasswarm.mavlink.dialect import M

# Messages the mock can stream, by id, and what each flavour streams unasked (PX4 does; ArduPilot
# streams nothing but HEARTBEAT until asked, see PROTOCOLS.md).
STREAMABLE = (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_ATTITUDE,
              M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
              M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE)
DEFAULT_INTERVALS_S = {
    "ardupilot": {},
    "px4": {M.MAVLINK_MSG_ID_SYS_STATUS: 1.0, M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0, M.MAVLINK_MSG_ID_ATTITUDE: 0.05,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0},
}
POSITION_MESSAGES = (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)

# type_mask bits of SET_POSITION_TARGET_LOCAL_NED
POS_IGNORED = 0b111
VEL_IGNORED = 0b111 << 3
YAW_IGNORED = 1 << 10
YAW_RATE_IGNORED = 1 << 11
TRACK_YAW_MIN_MPS = 0.5  # ArduCopter turns the nose along the track above about this speed
NED_FRAMES = (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED)
BODY_FRAMES = (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED)
SUPPORTED_FRAMES = {"ardupilot": NED_FRAMES + BODY_FRAMES, "px4": (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_NED)}


@dataclass
class MockVehicleParams:
    """Timings and limits, in sim seconds and SI units."""

    ekf_ready_s: float = 5.0  # arming is refused, and positions withheld, until then
    guid_timeout_s: float = 3.0  # ArduPilot GUID_TIMEOUT: stop without a setpoint for this long
    offboard_loss_s: float = 1.0  # PX4 COM_OF_LOSS_T: offboard signal lost -> hold
    offboard_warmup_s: float = 1.0  # PX4 >= 1.14: setpoints for this long before OFFBOARD
    offboard_min_rate_hz: float = 2.0  # PX4: the stream must run faster than this
    px4_default_takeoff_alt_m: float = 2.5  # MIS_TAKEOFF_ALT, used when param7 is NaN
    gps_failsafe_s: float = 1.0  # EKF failsafe (FS_EKF_ACTION / PX4 position loss): land after this
    # GCS failsafe (ArduPilot FS_GCS_ENABLE / FS_GCS_TIMEOUT, PX4 NAV_DLL_ACT / COM_DL_LOSS_T):
    # once a GCS was heard, its heartbeat silent for gcs_timeout_s in flight -> "rtl" or "land".
    # "default": as shipped, off on ArduPilot (FS_GCS_ENABLE 0), rtl on PX4 (its multicopter
    # airframes, SITL's 4001_gz_x500 too, set NAV_DLL_ACT 2); None: 5 s / 10 s likewise
    gcs_failsafe: str = "default"
    gcs_timeout_s: float | None = None
    land_speed_mps: float = 0.7
    rtl_speed_mps: float = 3.0
    position_gain_per_s: float = 1.0
    yaw_rate_max_dps: float = 90.0
    # how the vehicle answers a velocity setpoint (core/response.py RESPONSES): "ideal"
    # (quick, no dead time), or "sitl": as the flavour's SITL does (fitted to it)
    response: str = "ideal"
    # the autopilot's horizontal velocity estimate less the truth, in flight (PX4 SIH: 0.2-0.4
    # m/s, slowly varying): reported as the velocity, and what velocity setpoints are flown against
    velocity_estimate_error_ne_mps: tuple[float, float] = (0.0, 0.0)
    # m: the EKF's altitude off the truth, wandered there on the ground after home was set at
    # boot; home is set again at arming, where the estimate then is (PX4 SIH: 1.6 m once)
    ekf_alt_offset_m: float = 0.0


@dataclass
class Setpoint:
    vel_ned_mps: np.ndarray | None = None
    pos_ned_m: np.ndarray | None = None
    yaw_rad: float | None = None
    time_s: float = 0.0


@dataclass
class MockStats:
    setpoints: int = 0
    setpoints_ignored: int = 0
    setpoint_timeouts: int = 0
    max_setpoint_gap_s: float = 0.0  # while following setpoints in flight
    errors: int = 0
    reboots: int = 0
    failsafes: list[str] = field(default_factory=list)
    commands: dict[int, int] = field(default_factory=dict)


def _int(x: float, default: int = -1) -> int:
    """A float command parameter as an int; NaN or inf (unused params) become `default`."""
    return int(x) if math.isfinite(x) else default


def _yaw_matrix(yaw_rad: float) -> np.ndarray:
    """The body-to-NED rotation in 3-D: yaw in the horizontal, down unchanged."""
    m = np.eye(3)
    m[:2, :2] = yaw_matrix(yaw_rad)
    return m

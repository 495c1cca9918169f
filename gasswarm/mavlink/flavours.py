"""How ArduPilot and PX4 differ on the wire: autopilot id, mode encoding, and a few semantics.

Used by the MAVLink adapter to speak to either autopilot and by the mock autopilot to imitate
them, so both sides share one table. Sources: shared/PROTOCOLS.md, the autopilots' docs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gasswarm.mavlink.dialect import mavlink


@dataclass(frozen=True)
class Flavour:
    name: str
    autopilot: int  # HEARTBEAT.autopilot
    modes: dict[str, int]  # mode name -> HEARTBEAT.custom_mode
    velocity_mode: str  # the mode that follows SET_POSITION_TARGET_LOCAL_NED
    hold_mode: str
    land_mode: str
    # ArduPilot's NAV_TAKEOFF param7 is metres above home; PX4's is metres AMSL.
    takeoff_alt_amsl: bool
    # MAV_RESULT an autopilot gives when arming or a mode switch is refused.
    refusal_result: int
    # how long it keeps flying the last velocity setpoint when they stop (default parameters:
    # ArduPilot GUID_TIMEOUT, PX4 COM_OF_LOSS_T), so how far a vehicle we lost may have gone
    setpoint_timeout_s: float
    # the mode after boot and after a reboot
    boot_mode: str
    # the STATUSTEXT that refuses arming without a position estimate
    prearm_no_position_text: str
    # NAV_TAKEOFF: the mode it must be given in (ArduCopter: GUIDED), the mode it flies in, and
    # the mode it ends in (PX4: TAKEOFF, then HOLD); None: the mode stays as it is
    takeoff_needs_mode: str | None
    takeoff_mode: str | None
    takeoff_done_mode: str | None
    # with yaw and yaw rate both ignored in a setpoint: True turns the nose along the track
    # (ArduCopter's WP_YAW_BEHAVIOR default), False holds the heading (PX4)
    faces_along_track: bool
    # the GCS (datalink-loss) failsafe as shipped: ArduPilot FS_GCS_ENABLE 0 and FS_GCS_TIMEOUT
    # 5 s; PX4 multicopter airframes NAV_DLL_ACT 2 (RTL) and COM_DL_LOSS_T 10 s
    gcs_failsafe_default: str
    gcs_timeout_default_s: float
    # a peer whose reports have stopped: the speed its autopilot may fly on at when left alone
    # (ArduPilot: its last setpoint for GUID_TIMEOUT, then it brakes and holds in GUIDED; PX4
    # without RC takes its offboard-loss RTL at MPC_XY_CRUISE, 5 m/s), and how long its disc of
    # where it may be is kept before it is dropped (ArduPilot: it holds where it stopped, within
    # the disc; PX4: an RTL course the disc cannot follow for long)
    silent_speed_mps: float
    silent_horizon_s: float
    # the modes a ground station may switch a vehicle to through the relay: to take it over
    # (hover, land, return; PX4's position control for a pilot). Not STABILIZE, ACRO, MANUAL and
    # the like: without a pilot on the sticks those drop or flip it
    takeover_modes: tuple[str, ...] = ()

    def mode_name(self, custom_mode: int) -> str:
        for name, value in self.modes.items():
            if value == custom_mode:
                return name
        return f"MODE({custom_mode:#x})" if self is PX4 else f"MODE({custom_mode})"

    def mode_params(self, mode: str) -> tuple[float, float, float]:
        """param1..param3 of MAV_CMD_DO_SET_MODE for `mode`."""
        custom = self.modes[mode]
        flag = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        if self is PX4:
            return flag, float((custom >> 16) & 0xFF), float((custom >> 24) & 0xFF)
        return flag, float(custom), 0.0

    def mode_from_params(self, param2: float, param3: float) -> str | None:
        """Inverse of mode_params (for the mock): the mode name, or None if unknown."""
        if not (math.isfinite(param2) and math.isfinite(param3 if self is PX4 else 0.0)):
            return None
        if self is PX4:
            custom = (int(param2) << 16) | (int(param3) << 24)
        else:
            custom = int(param2)
        for name, value in self.modes.items():
            if value == custom:
                return name
        return None


def _px4(main: int, sub: int = 0) -> int:
    """PX4 custom_mode: main mode in bits 16-23, sub mode in bits 24-31."""
    return (main << 16) | (sub << 24)


ARDUPILOT = Flavour(
    name="ardupilot",
    autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes={"STABILIZE": 0, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "BRAKE": 17},
    velocity_mode="GUIDED",
    hold_mode="BRAKE",
    land_mode="LAND",
    takeoff_alt_amsl=False,
    refusal_result=mavlink.MAV_RESULT_FAILED,
    setpoint_timeout_s=3.0,
    boot_mode="STABILIZE",
    prearm_no_position_text="PreArm: Need Position Estimate",
    takeoff_needs_mode="GUIDED",
    takeoff_mode=None,
    takeoff_done_mode=None,
    faces_along_track=True,
    gcs_failsafe_default="off",
    gcs_timeout_default_s=5.0,
    silent_speed_mps=0.0,
    silent_horizon_s=10.0,
    takeover_modes=("LOITER", "BRAKE", "LAND", "RTL"),
)

PX4 = Flavour(
    name="px4",
    autopilot=mavlink.MAV_AUTOPILOT_PX4,
    modes={"MANUAL": _px4(1), "POSCTL": _px4(3), "OFFBOARD": _px4(6), "READY": _px4(4, 1),
           "TAKEOFF": _px4(4, 2), "HOLD": _px4(4, 3), "RTL": _px4(4, 5), "LAND": _px4(4, 6)},
    velocity_mode="OFFBOARD",
    hold_mode="HOLD",
    land_mode="LAND",
    takeoff_alt_amsl=True,
    refusal_result=mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    setpoint_timeout_s=1.0,
    boot_mode="HOLD",
    prearm_no_position_text="Preflight Fail: No valid position estimate",
    takeoff_needs_mode=None,
    takeoff_mode="TAKEOFF",
    takeoff_done_mode="HOLD",
    faces_along_track=False,
    gcs_failsafe_default="rtl",
    gcs_timeout_default_s=10.0,
    silent_speed_mps=5.0,
    silent_horizon_s=5.0,
    takeover_modes=("HOLD", "LAND", "RTL", "POSCTL"),
)

FLAVOURS = {f.name: f for f in (ARDUPILOT, PX4)}


def down_modes(flavour: Flavour) -> tuple[str, ...]:
    """The autopilot's own ways down: LAND and RTL (a failsafe's, or asked by the bridge)."""
    return flavour.land_mode, "RTL"


def flying_modes(flavour: Flavour) -> tuple[str, ...]:
    """The modes a vehicle is in while the bridge flies it: its velocity mode, and those PX4
    passes by itself (TAKEOFF, then HOLD after a take-off; HOLD on an offboard loss)."""
    return tuple(m for m in (flavour.velocity_mode, flavour.takeoff_mode, flavour.takeoff_done_mode) if m)


def bridge_modes(flavour: Flavour) -> tuple[str, ...]:
    """The modes a vehicle is in while the bridge flies it, lands it or returns it. Armed in any
    other, someone else has it: a pilot, a GCS, a failsafe of the autopilot's own."""
    return flying_modes(flavour) + down_modes(flavour)


def flavour_for_autopilot(autopilot: int) -> Flavour | None:
    for f in FLAVOURS.values():
        if f.autopilot == autopilot:
            return f
    return None

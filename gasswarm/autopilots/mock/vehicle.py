"""MockVehicle: the autopilot logic of one simulated multirotor, ArduPilot or PX4 flavoured.

Transport-free: it takes decoded MAVLink messages in `handle()`, advances its dynamics in
`step()`, and writes what it sends through a MAVLink encoder the caller wires to a socket.
Times are sim seconds (the mock's speed-up clock). The behaviour it imitates is listed in
shared/PROTOCOLS.md; where the mock simplifies, the docstring of the method says so.
"""

from __future__ import annotations

import math
import time
from typing import Callable

from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.dialect import M, mavlink
from gasswarm.mavlink.flavours import Flavour
from gasswarm.autopilots.mock.commands import MockCommands
from gasswarm.autopilots.mock.failsafes import MockFailsafes
from gasswarm.autopilots.mock.motion import MockMotion
from gasswarm.autopilots.mock.telemetry import MockTelemetry
from gasswarm.autopilots.mock.types import DEFAULT_INTERVALS_S, MockStats, MockVehicleParams, Setpoint
from gasswarm.autopilots.dynamics import MultirotorDynamics
from gasswarm.core.response import RESPONSES


class MockVehicle(MockCommands, MockFailsafes, MockMotion, MockTelemetry):
    """One simulated vehicle, its parts one concept each (commands, failsafes, motion,
    telemetry); the state they share is set up here."""

    def __init__(self, sysid: int, flavour: Flavour, home: LocalFrame, send: Callable[[bytes], None],
                 params: MockVehicleParams | None = None, dynamics: MultirotorDynamics | None = None,
                 start_time_s: float = 0.0, epoch_unix_s: float | None = None) -> None:
        self.sysid = sysid
        self.flavour = flavour
        self.home = home
        # the home altitude it reports (AMSL): set at boot on the true ground, and again at arming
        self.home_alt_reported_m = home.alt_amsl_m
        self.params = params or MockVehicleParams()
        # as the flavour's SITL answers a velocity setpoint (autopilots/dynamics.py)
        response = RESPONSES[flavour.name if self.params.response == "sitl" else self.params.response]
        self.dynamics = dynamics or MultirotorDynamics.responding_like(response)
        self.stats = MockStats()
        self.mav = mavlink.MAVLink(_Writer(send), srcSystem=sysid, srcComponent=M.MAV_COMP_ID_AUTOPILOT1)
        self.boot_s = start_time_s
        self.epoch_unix_s = time.time() if epoch_unix_s is None else epoch_unix_s
        self.armed = False
        self.mode = flavour.boot_mode
        self.yaw_rad = 0.0
        self.yaw_target_rad: float | None = None
        # rad/s the setpoints ask for; None with no yaw target: ArduPilot's WP_YAW_BEHAVIOR,
        # the nose along the track
        self.yaw_rate_cmd_radps: float | None = 0.0
        self.yaw_rate_radps = 0.0  # what it turns at (ATTITUDE.yawspeed)
        self.setpoint: Setpoint | None = None
        self.takeoff_alt_m: float | None = None
        self.stream_start_s: float | None = None  # PX4: start of the current unbroken setpoint stream
        self.last_setpoint_s: float | None = None
        self.guided_timed_out = False
        self.intervals_s: dict[int, float] = dict(DEFAULT_INTERVALS_S[flavour.name])
        self.next_due_s: dict[int, float] = {}
        self.next_heartbeat_s = start_time_s
        self.last_step_s = start_time_s
        self._warned: set[str] = set()
        self.first_armed_s: float | None = None  # timed faults count from here
        self.silent_until_s = -math.inf  # rebooting: deaf and mute
        self.gps_lost_from_s: float | None = None
        self.last_gcs_heartbeat_s: float | None = None  # None: no GCS heard since boot
        self.gps_lost_until_s = -math.inf
        # fault injection: a command id -> MAV_RESULT to answer instead, or None to handle it
        self.forced_result: Callable[[int], int | None] = lambda command: None
        self.ack_lost: Callable[[], bool] = lambda: False  # the fault that loses an ACK, not its command


class _Writer:
    """File-like sink for pymavlink's encoder."""

    def __init__(self, send: Callable[[bytes], None]) -> None:
        self._send = send

    def write(self, buf: bytes) -> None:
        self._send(bytes(buf))

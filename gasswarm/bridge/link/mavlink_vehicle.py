"""MavlinkVehicle: a pymavlink link to one ArduPilot or PX4 vehicle.

The link's I/O runs on a LoopThread (one event loop, shared by every link of a swarm): the
socket is read as data arrives and the latest state kept (a one-read-per-tick loop acts on
stale positions, see PROTOCOLS.md), and a timer sends the GCS heartbeat at 1 Hz, TIMESYNC at
1 Hz and streams velocity setpoints at `setpoint_rate_hz`. The stream sends zero velocity when
the controller's last command is older than `command_max_age_s`, so a stalled control loop
stops the vehicle instead of flying it blind. Every wait is bounded and measured on the shared
(speed-up) clock. A link made without an I/O loop runs its own.

Only messages from the configured sysid/compid count, and from the peers the scenario names
(link/peers.py); the rest are counted and named once in the log. A UDP link hears only the
vehicle's address once it has been heard. With a signing key (MAVLink 2) every outgoing message
is signed, and every message heard must be signed by its sender's own key (its vehicle's, or
each peer's: mavlink/signing.py); the rest is rejected and counted. With a
TlogWriter every message heard and sent goes to a .tlog as well (mavlink/tlog.py); with
`forward`, each message of its vehicle's system goes on to a GCS (bridge/gcs/relay.py).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from typing import Callable

import numpy as np

from gasswarm.bridge.link.command_protocol import CommandProtocol
from gasswarm.bridge.link.flight_procedures import FlightProcedures
from gasswarm.bridge.link.loop_thread import LoopThread
from gasswarm.bridge.link.peers import PeerTable, PlausibleTrack
from gasswarm.bridge.link.setpoint_stream import SetpointStream
from gasswarm.bridge.link.settings import LinkCounters, LinkSettings
from gasswarm.bridge.link.telemetry import GROUND_ALT_MEDIAN_OF, HOME_MEDIAN_OF, TelemetryDecoder
from gasswarm.bridge.link.transport import LinkTransport
from gasswarm.bridge.link.vehicle_link import VehicleLink
from gasswarm.bridge.link.velocity_bias import VelocityBias
from gasswarm.core.clock import ScaledClock
from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.dialect import M, mavlink
from gasswarm.mavlink.flavours import Flavour
from gasswarm.mavlink.signing import SignatureCheck
from gasswarm.mavlink.tlog import TlogWriter


class MavlinkVehicle(LinkTransport, TelemetryDecoder, SetpointStream, CommandProtocol, FlightProcedures, VehicleLink):
    """One vehicle's link, its parts one concept each (transport, telemetry, setpoint stream,
    command protocol, flight procedures); the state they share is set up here."""

    def __init__(self, name: str, connection: str, sysid: int, frame: LocalFrame, clock: ScaledClock,
                 settings: LinkSettings | None = None, compid: int = M.MAV_COMP_ID_AUTOPILOT1,
                 log: Callable[[str], None] = print, io_loop: LoopThread | None = None,
                 tlog: TlogWriter | None = None, forward: Callable[[object], None] | None = None) -> None:
        self.name, self.connection, self.sysid, self.compid = name, connection, sysid, compid
        self._tlog = tlog  # every message in and out, closed with the link
        self._forward = forward  # gets each message of its vehicle's system, as heard: the GCS relay
        self.frame, self.clock = frame, clock
        self.settings = settings or LinkSettings()
        self.log = log
        self.counters = LinkCounters()
        self.flavour: Flavour | None = None
        self._conn = None
        self._parser = mavlink.MAVLink(None)  # what it hears: signatures are SignatureCheck's, per sender
        self._parser.robust_parsing = True  # garbage on the wire becomes BAD_DATA, not an exception
        # each sender with a key must sign with it: its own vehicle's (when signed), each peer's;
        # an unsigned vehicle's link still checks the peers whose keys it has
        self._keys = dict(self.settings.peers.keys)
        if self.settings.signing_key is not None:
            self._keys[self.sysid] = self.settings.signing_key
        self._signatures = SignatureCheck(self._keys.get) if self._keys else None
        self._refusals_logged: dict[tuple[int, str], float] = {}  # (sysid, why) -> when last logged
        self._udp_from: tuple[str, int] | None = None  # a UDP link hears only this address, once known
        self._vehicle_heard = False  # its HEARTBEAT was in the datagram just parsed
        self._lock = threading.Lock()  # guards the telemetry fields below
        self._send_lock = threading.Lock()  # pymavlink's encoder is not thread-safe
        self._ack_cond = threading.Condition()
        self._acks: dict[int, tuple[int, int]] = {}  # command -> (generation, result)
        self._closed = threading.Event()
        self._io = io_loop
        self._own_io = False  # made in connect() when none was given; closed with the link
        self._reader_fd: int | None = None  # the socket the I/O loop watches
        self._tick_handle = None  # the I/O loop's timer for the periodic sends
        self._next_hb_s = self._next_ts_s = -math.inf
        self._heartbeat_seen = threading.Event()
        self._position_seen = threading.Event()
        self._threads: list[threading.Thread] = []
        self._armed = False
        self._mode = "?"
        self._last_heartbeat_s = -math.inf
        self._heartbeats = 0  # its vehicle's HEARTBEATs heard
        self._pos_ned = np.zeros(3)
        self._vel_ned = np.zeros(3)
        self._alt_rel_m = 0.0
        self._home_amsl_m = 0.0
        self._home_samples: deque = deque(maxlen=HOME_MEDIAN_OF)
        self._ground_alts: deque = deque(maxlen=GROUND_ALT_MEDIAN_OF)  # AMSL, while disarmed
        self._home_fixed_amsl_m: float | None = None  # home while armed: the ground at arming
        self._yaw_rad = math.nan  # unknown until the first ATTITUDE
        self._yaw_rate_radps = 0.0
        self._on_ground: bool | None = None  # EXTENDED_SYS_STATE's landed_state; None: not said
        self._yaw_time_s = -math.inf
        self._last_setpoint_s: float | None = None  # clock time of the stream's last setpoint
        self._boot_s = 0.0
        self._bias = VelocityBias(tau_s=self.settings.velocity_bias_tau_s or 1.0)
        self._pos_time_s = -math.inf
        self._pos_boot_ms = 0
        self._streaming = False
        self._cmd_vel = np.zeros(3)
        self._cmd_time_s = -math.inf
        self._stale = False
        self._nonfinite_said = False
        self._cmd_wall_s: float | None = None  # a decision's input time, cleared when sent
        self._next_sp_s = -math.inf  # clock time of the stream's next periodic setpoint
        self._foreign_seen: set[tuple[int, int]] = set()
        self._statustext_logged: dict[str, tuple[float, int]] = {}  # text -> (when logged, repeats since)
        self._seek_state: int | None = None  # announced to the others once the seek ended at the source
        self._next_seek_s = math.inf
        self._own_track = PlausibleTrack()  # its own positions: a spoofed jump is refused
        self.peer_table = PeerTable(self.settings.peers.sysids, self.settings.peers.speed_bound_mps, clock.now,
                                    self.counters, log, name)
        self._rtts_s: deque = deque(maxlen=9)
        self._arrival_times_s: dict[int, deque] = {}  # its vehicle's message id -> when the last few came (clock)
        self._latency_s = 0.0
        self.last_setpoint_wall_s = 0.0

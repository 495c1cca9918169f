"""MavlinkVehicle: a pymavlink link to one ArduPilot or PX4 vehicle.

The link's I/O runs on a LoopThread (one event loop, shared by every link of a swarm): the
socket is read as data arrives and the latest state kept (a one-read-per-tick loop acts on
stale positions, see PROTOCOLS.md), and a timer sends the GCS heartbeat at 1 Hz, TIMESYNC at
1 Hz and streams velocity setpoints at `setpoint_rate_hz`. The stream sends zero velocity when
the controller's last command is older than `command_max_age_s`, so a stalled control loop
stops the vehicle instead of flying it blind. Every wait is bounded and measured on the shared
(speed-up) clock. A link made without an I/O loop runs its own.

Only messages from the configured sysid/compid count; the rest are counted and named once in
the log. With a signing key (MAVLink 2 signing, pymavlink's implementation) every outgoing
message is signed and unsigned or wrongly signed telemetry is rejected and counted.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from gasswarm.mavlink.flavours import ARDUPILOT, PX4, Flavour, flavour_for_autopilot
from gasswarm.bridge.loop_thread import LoopError, LoopThread
from gasswarm.core.local_frame import LocalFrame
from gasswarm.mavlink.dialect import VELOCITY_TYPE_MASK, command_name, mavlink, mavutil, result_name
from gasswarm.bridge.vehicle_link import CommandRefused, LinkError, LinkTimeout, VehicleLink
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.bridge.velocity_bias import VelocityBias
from gasswarm.core.clock import ScaledClock

M = mavlink
GCS_COMPONENT = M.MAV_COMP_ID_MISSIONPLANNER
READ_WAIT_S = 0.05  # a serial reader thread's longest wait, so it notices close()
UDP_BATCH = 64  # datagrams read per wake-up at most: one busy link must not starve the others
RECONNECT_PAUSE_S = 1.0  # wall seconds between reconnect rounds (each: connect_tries attempts)
ATTITUDE_RATE_HZ = 5.0  # only the yaw is used (sensor directions), and it changes slowly
TRIGGERED_BACKSTOP = 1.2  # periods after a triggered setpoint before the stream sends again
HOME_MEDIAN_OF = 31  # position reports the home altitude is the median of
# a flight procedure's timeout counts the autopilot's own seconds, but at most this many times
# as many of the bridge's: an autopilot whose time stands still (hung) still ends the wait
VEHICLE_TIME_SLACK = 4.0
# a silence of the setpoint stream this fraction of the autopilot's setpoint timeout is
# counted as a gap: on a lossy link the autopilot's gap is ours plus the setpoints lost on
# either side (PX4 on the mock, 20 % loss + 200 ms: it went to HOLD with no gap counted here)
STREAM_GAP_FRACTION = 0.5


@dataclass
class LinkSettings:
    """Timings in vehicle seconds, rates in Hz of vehicle time."""

    heartbeat_timeout_s: float = 15.0
    ack_timeout_s: float = 1.5
    # a command without an ACK, or answered TEMPORARILY_REJECTED, is sent again, this many times
    # in all: on a lossy radio (20 % each way) one attempt in three gets no ACK
    ack_attempts: int = 8
    position_timeout_s: float = 90.0  # ArduPilot sends no position until its EKF has one (~40 s)
    arm_attempts: int = 30
    arm_retry_s: float = 2.0
    takeoff_timeout_s: float = 60.0
    land_timeout_s: float = 60.0
    setpoint_rate_hz: float = 10.0
    telemetry_rate_hz: float = 10.0
    command_max_age_s: float = 0.5
    offboard_warmup_s: float = 1.5  # PX4 wants > 2 Hz setpoints for 1 s before OFFBOARD
    gcs_sysid: int = 255
    signing_key: bytes | None = None  # 32 bytes: sign everything, accept only signed telemetry
    timesync_period_s: float = 1.0  # TIMESYNC round trips measure the link's latency
    # the autopilot's velocity estimate off its own position track (PX4 SIH: 0.29 m/s rms,
    # wandering over seconds) is measured and taken out of every setpoint, low-passed over this
    # long (1 s was the best of 1-5 s offline); None: not corrected (the default: on a real GPS
    # a position glitch would become a setpoint error)
    velocity_bias_tau_s: float | None = None
    # TCP: connection attempts per round and the wall seconds between them (pymavlink's); after a
    # failed round the link waits RECONNECT_PAUSE_S and tries again until it is closed
    connect_tries: int = 10
    connect_retry_wall_s: float = 0.5


@dataclass
class LinkCounters:
    messages: int = 0
    foreign: int = 0  # from another sysid/compid than the configured vehicle
    setpoints_sent: int = 0
    stale_commands: int = 0  # setpoints sent as zero because the controller was silent
    unsigned_rejected: int = 0
    bad_signature: int = 0
    reboots: int = 0  # the autopilot's boot time went backwards
    command_retries: int = 0
    bad_position: int = 0  # GLOBAL_POSITION_INT without a fix or off the globe, dropped
    bad_attitude: int = 0  # ATTITUDE with a yaw that is not a finite number, dropped
    stream_gaps: int = 0  # setpoint stream silent longer than the autopilot's setpoint timeout
    velocity_bias_max_mps: float = 0.0  # the largest velocity-estimate bias taken out of the setpoints
    statustexts: deque = field(default_factory=lambda: deque(maxlen=50))
    # wall seconds from a decision's sensor read (command_velocity's input_wall_s) to its setpoint
    # leaving the socket; commands without inputs (the zero of a hold or a stop) are not counted
    command_to_setpoint_s: deque = field(default_factory=lambda: deque(maxlen=100_000))

    def public(self) -> dict:
        return {k: getattr(self, k) for k in ("messages", "foreign", "setpoints_sent", "stale_commands",
                                               "unsigned_rejected", "bad_signature", "reboots", "command_retries",
                                               "bad_position", "bad_attitude", "stream_gaps",
                                               "velocity_bias_max_mps")}


class MavlinkVehicle(VehicleLink):
    def __init__(self, name: str, connection: str, sysid: int, frame: LocalFrame, clock: ScaledClock,
                 settings: LinkSettings | None = None, compid: int = M.MAV_COMP_ID_AUTOPILOT1,
                 log: Callable[[str], None] = print, io_loop: LoopThread | None = None) -> None:
        self.name, self.connection, self.sysid, self.compid = name, connection, sysid, compid
        self.frame, self.clock = frame, clock
        self.settings = settings or LinkSettings()
        self.log = log
        self.counters = LinkCounters()
        self.flavour: Flavour | None = None
        self._conn = None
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
        self._pos_ned = np.zeros(3)
        self._vel_ned = np.zeros(3)
        self._alt_rel_m = 0.0
        self._home_amsl_m = 0.0
        self._home_samples: deque = deque(maxlen=HOME_MEDIAN_OF)
        self._yaw_rad = math.nan  # unknown until the first ATTITUDE
        self._yaw_rate_radps = 0.0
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
        self._cmd_wall_s: float | None = None  # a decision's input time, cleared when sent
        self._next_sp_s = -math.inf  # clock time of the stream's next periodic setpoint
        self._foreign_seen: set[tuple[int, int]] = set()
        self._rtts_s: deque = deque(maxlen=9)
        self._latency_s = 0.0
        self.last_setpoint_wall_s = 0.0

    # ------------------------------------------------------------------ link
    def connect(self) -> None:
        s = self.settings
        try:
            # no pymavlink autoreconnect: it reconnects inside recv/write, blocking the I/O loop of
            # every link; a TCP autopilot (SITL) that restarts is reconnected by _reconnect
            self._conn = mavutil.mavlink_connection(self.connection, source_system=s.gcs_sysid,
                                                    source_component=GCS_COMPONENT, retries=s.connect_tries,
                                                    reconnect_delay=s.connect_retry_wall_s, autoreconnect=False)
        except (OSError, ValueError) as e:
            raise LinkError(f"{self.name}: cannot open {self.connection!r}: {e}") from None
        self._conn.mav.robust_parsing = True
        if s.signing_key is not None:
            self._conn.setup_signing(s.signing_key, sign_outgoing=True, allow_unsigned_callback=self._unsigned)
        if self._io is None:
            self._io, self._own_io = LoopThread(self.name, log=self.log), True
        if not self._on_socket:  # serial: a reader thread
            t = threading.Thread(target=self._read_loop, name=f"{self.name}-reader", daemon=True)
            t.start()
            self._threads.append(t)
        self._io.call(self._attach)
        if not self.clock.wait(self._heartbeat_seen, s.heartbeat_timeout_s):
            raise LinkTimeout(f"{self.name}: no HEARTBEAT from sysid {self.sysid} on {self.connection} "
                              f"within {s.heartbeat_timeout_s:g} s")
        self.log(f"{self.name}: {self.flavour.name if self.flavour else 'unknown'} autopilot, "
                 f"sysid {self.sysid}, mode {self._mode}")
        if self.flavour is None:
            raise LinkError(f"{self.name}: autopilot type of sysid {self.sysid} is neither ArduPilot nor PX4")

    def close(self) -> None:
        self._closed.set()
        if self._io is not None:
            try:
                self._io.call(self._detach)
            except LoopError as e:
                self.log(f"{self.name}: {e}")
        for t in self._threads:
            t.join(timeout=2)
        if self._conn is not None:
            try:
                self._conn.close()
            except (OSError, AttributeError):  # a TCP link caught mid-reconnect has no socket
                pass
        if self._own_io:
            self._io.close()

    # ------------------------------------------------------------------ on the I/O loop
    def _attach(self) -> None:
        """Watch the socket and start the periodic sends (I/O loop)."""
        self._watch_socket()
        self._next_hb_s = self._next_ts_s = self._next_sp_s = self.clock.now()
        self._tick()

    def _detach(self) -> None:
        self._unwatch_socket()
        if self._tick_handle is not None:
            self._tick_handle.cancel()
            self._tick_handle = None

    def _watch_socket(self) -> None:
        port = getattr(self._conn, "port", None)
        if self._on_socket and port is not None and not self._closed.is_set():
            self._reader_fd = port.fileno()
            self._io.add_reader(self._reader_fd, self._on_readable)

    @property
    def _on_socket(self) -> bool:
        """TCP or UDP: read by the I/O loop (anything else has a reader thread)."""
        return isinstance(self._conn, (mavutil.mavtcp, mavutil.mavudp))

    def _unwatch_socket(self) -> None:
        if self._reader_fd is not None:
            self._io.remove_reader(self._reader_fd)
            self._reader_fd = None

    @property
    def seconds_since_heartbeat(self) -> float:
        return self.clock.now() - self._last_heartbeat_s

    @property
    def seconds_since_position(self) -> float:
        return self.clock.now() - self._pos_time_s

    @property
    def latency_s(self) -> float:
        """One-way link latency (vehicle seconds): half the median TIMESYNC round trip, 0 until
        measured. Telemetry is this old when it arrives; a setpoint takes this long to act."""
        return self._latency_s

    def _unsigned(self, mav, msg_id: int) -> bool:
        """pymavlink asks whether to accept an unsigned (or badly signed) message: never."""
        self.counters.unsigned_rejected += 1
        return False

    # ------------------------------------------------------------------ reader
    def _on_readable(self) -> None:
        """The socket has data (I/O loop): read what is there, decode it, keep the state.
        Whole chunks are parsed at once: pymavlink's recv_match reads a TCP stream a few bytes
        at a time, two system calls and a loop per message."""
        conn = self._conn
        try:
            if isinstance(conn, mavutil.mavtcp):
                try:
                    data = conn.port.recv(65536)
                except BlockingIOError:
                    return
                if not data:  # the autopilot closed the connection
                    raise ConnectionResetError("connection closed by the autopilot")
                chunks = [data]
            else:
                chunks = []
                for _ in range(UDP_BATCH):
                    data = conn.recv()  # one datagram; keeps pymavlink's list of UDP peers
                    if not data:
                        break
                    chunks.append(data)
        except OSError as e:
            if isinstance(conn, mavutil.mavtcp):
                self._lost_tcp(e)
            else:  # a UDP error (ICMP unreachable) is not the end of the link
                self.log(f"{self.name}: link read error: {e}")
            return
        for data in chunks:
            for msg in conn.mav.parse_buffer(data) or ():
                self._on_message(msg)

    def _lost_tcp(self, error: OSError) -> None:
        """The TCP connection broke (I/O loop): stop watching it and reconnect on a thread,
        as SITL restarting closes the socket. Sends meanwhile are dropped by pymavlink."""
        self.log(f"{self.name}: {error}: reconnecting to {self.connection}")
        self._unwatch_socket()
        port, self._conn.port = self._conn.port, None
        try:
            port.close()
        except OSError:
            pass
        threading.Thread(target=self._reconnect, name=f"{self.name}-reconnect", daemon=True).start()

    def _reconnect(self) -> None:
        while not self._closed.is_set():
            try:
                self._conn.do_connect()  # pymavlink's: its tries and delay, then raises
            except OSError as e:
                self.log(f"{self.name}: reconnect failed: {e}; trying again")
                self._closed.wait(RECONNECT_PAUSE_S)
                continue
            self.log(f"{self.name}: reconnected to {self.connection}")
            self._io.call_soon(self._watch_socket)
            return

    def _read_loop(self) -> None:
        """Serial and other links that are not sockets: a thread of their own."""
        while not self._closed.is_set():
            try:
                msg = self._conn.recv_match(blocking=True, timeout=READ_WAIT_S)
            except (OSError, ValueError) as e:  # a port error must not kill the reader
                self.log(f"{self.name}: link read error: {e}")
                self._closed.wait(0.1)
                continue
            if msg is not None:
                self._on_message(msg)

    def _on_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            if self.settings.signing_key is not None:
                self.counters.bad_signature = self._conn.mav.signing.badsig_count
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src != (self.sysid, self.compid):
            self.counters.foreign += 1
            if src not in self._foreign_seen and src[0] != self.settings.gcs_sysid:
                self._foreign_seen.add(src)
                self.log(f"{self.name}: ignoring {kind} and everything else from sysid {src[0]} compid {src[1]} "
                         f"(this link expects sysid {self.sysid} compid {self.compid})")
            return
        self.counters.messages += 1
        now = self.clock.now()
        if kind == "HEARTBEAT":
            if msg.type == M.MAV_TYPE_GCS:
                return
            flavour = flavour_for_autopilot(msg.autopilot)
            with self._lock:
                self.flavour = self.flavour or flavour
                self._armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                self._mode = (self.flavour or ARDUPILOT).mode_name(msg.custom_mode)
                self._last_heartbeat_s = now
            self._heartbeat_seen.set()
        elif kind == "GLOBAL_POSITION_INT":
            if (msg.lat == 0 and msg.lon == 0) or abs(msg.lat) > 900_000_000 or abs(msg.lon) > 1_800_000_000:
                self.counters.bad_position += 1  # no fix (0, 0) or not a place on Earth
                return
            if 0 < self._pos_boot_ms - msg.time_boot_ms < 1000:
                return  # overtaken by a newer one (a reordering link): keep the newer
            self._pos_boot_ms = msg.time_boot_ms
            alt_amsl = msg.alt / 1000.0
            pos = self.frame.to_ned(msg.lat / 1e7, msg.lon / 1e7, alt_amsl)
            # height above home from alt less a median of (alt - relative_alt): PX4 SIH's
            # relative_alt jumps by up to 1.5 m in one report in seven while alt stays smooth
            self._home_samples.append(alt_amsl - msg.relative_alt / 1000.0)
            home = float(np.median(self._home_samples))
            vel = np.array([msg.vx, msg.vy, msg.vz], dtype=float) / 100.0
            if self.settings.velocity_bias_tau_s is not None:
                self._bias.update(msg.time_boot_ms / 1000.0, pos, vel)
                self.counters.velocity_bias_max_mps = round(max(self.counters.velocity_bias_max_mps,
                                                                float(np.hypot(*self._bias.bias_ne_mps))), 3)
            with self._lock:
                self._pos_ned = pos
                self._vel_ned = vel
                self._alt_rel_m = alt_amsl - home
                self._home_amsl_m = home
                self._boot_time(msg.time_boot_ms / 1000.0)
                self._pos_time_s = now
            self._position_seen.set()
        elif kind == "ATTITUDE":
            if not (math.isfinite(msg.yaw) and math.isfinite(msg.yawspeed)):
                self.counters.bad_attitude += 1  # a NaN heading would turn every sensor direction
                return
            with self._lock:
                self._yaw_rad = float(msg.yaw)
                self._yaw_rate_radps = float(msg.yawspeed)
                self._yaw_time_s = now
        elif kind == "SYSTEM_TIME":
            with self._lock:
                self._boot_time(msg.time_boot_ms / 1000.0)
        elif kind == "COMMAND_ACK":
            with self._ack_cond:
                gen = self._acks.get(msg.command, (0, 0))[0] + 1
                self._acks[msg.command] = (gen, msg.result)
                self._ack_cond.notify_all()
        elif kind == "TIMESYNC":
            if msg.tc1 != 0 and 0 < msg.ts1:  # the answer to ours: ts1 is our send time (ns)
                rtt = now - msg.ts1 / 1e9
                if 0 <= rtt < 10.0:
                    self._rtts_s.append(rtt)
                    self._latency_s = float(np.median(self._rtts_s)) / 2.0  # read every tick: keep it
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.counters.statustexts.append((now, msg.severity, text))
            self.log(f"{self.name}: autopilot says: {text}")

    def _boot_time(self, boot_s: float) -> None:
        """Keep the autopilot's boot time (caller holds the lock); it only runs backwards on a reboot."""
        if boot_s + 1.0 < self._boot_s:
            self.counters.reboots += 1
            self.log(f"{self.name}: the autopilot rebooted (boot time {self._boot_s:.1f} s -> {boot_s:.1f} s)")
        self._boot_s = boot_s

    def state(self) -> VehicleState | None:
        if not self._position_seen.is_set():
            return None
        with self._lock:
            # over the ground, as the positions go: what the envelope and the swarm work in
            ground = self._vel_ned + np.array([*self._bias.bias_ne_mps, 0.0])
            return VehicleState(time_s=self._pos_time_s, pos_ned_m=self._pos_ned.copy(),
                                vel_ned_mps=ground, alt_rel_m=self._alt_rel_m,
                                yaw_rad=self._yaw_rad, armed=self._armed, mode=self._mode,
                                boot_time_s=self._boot_s, yaw_time_s=self._yaw_time_s,
                                yaw_rate_radps=self._yaw_rate_radps)

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def armed(self) -> bool:
        return self._armed

    # ------------------------------------------------------------------ writer
    def _send(self, fn_name: str, *args) -> None:
        with self._send_lock:
            getattr(self._conn.mav, fn_name)(*args)

    def _tick(self) -> None:
        """The periodic sends (I/O loop): heartbeat, TIMESYNC, the setpoint stream."""
        self._tick_handle = None
        if self._closed.is_set():
            return
        s = self.settings
        now = self.clock.now()
        try:
            if now >= self._next_hb_s:
                self._send("heartbeat_send", M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
                self._next_hb_s = max(self._next_hb_s + 1.0, now)
            if now >= self._next_ts_s:
                self._send("timesync_send", 0, max(int(now * 1e9), 1))
                self._next_ts_s = max(self._next_ts_s + s.timesync_period_s, now)
            if self._streaming and now >= self._next_sp_s:
                self._send_setpoint(now)
                self._next_sp_s = max(self._next_sp_s + 1.0 / s.setpoint_rate_hz, now)
        except OSError as e:
            self.log(f"{self.name}: link write error: {e}")
        finally:  # whatever failed, the stream goes on: it is what stops a vehicle safely
            # a triggered setpoint (command_velocity(send_now)) moves _next_sp_s on from
            # another thread: the timer then finds nothing due and waits again
            wake = min(self._next_hb_s, self._next_ts_s, self._next_sp_s if self._streaming else math.inf)
            self._tick_handle = self._io.call_later(self.clock.wall(max(wake - self.clock.now(), 0.0005)),
                                                    self._tick)

    def _restart_stream(self) -> None:
        """A new stream (I/O loop): its first setpoint goes now."""
        self._next_sp_s = self.clock.now()
        if self._tick_handle is not None:
            self._tick_handle.cancel()
        self._tick()

    def _send_setpoint(self, now: float) -> None:
        with self._lock:
            vel, age, cmd_wall = self._cmd_vel.copy(), now - self._cmd_time_s, self._cmd_wall_s
            self._cmd_wall_s = None
        if age > self.settings.command_max_age_s and np.any(vel):  # a stale stop is still a stop
            vel = np.zeros(3)
            if not self._stale:
                self._stale = True
                self.log(f"{self.name}: no command for {age:.1f} s, sending zero velocity")
            self.counters.stale_commands += 1
        else:
            self._stale = False
        vel[:2] -= self._bias.bias_ne_mps  # flown against the autopilot's own (biased) estimate
        boot_ms = int(self._boot_s * 1000) & 0xFFFFFFFF
        # yaw rate 0: hold the heading (the sensor ring keeps its bearing on both autopilots)
        self._send("set_position_target_local_ned_send", boot_ms, self.sysid, self.compid,
                   M.MAV_FRAME_LOCAL_NED, VELOCITY_TYPE_MASK, 0, 0, 0,
                   float(vel[0]), float(vel[1]), float(vel[2]), 0, 0, 0, 0, 0)
        self.counters.setpoints_sent += 1
        timeout_s = self.flavour.setpoint_timeout_s if self.flavour else 1.0
        if self._last_setpoint_s is not None and now - self._last_setpoint_s > STREAM_GAP_FRACTION * timeout_s:
            # maybe long enough for the autopilot to give up on us (PX4: HOLD): the runner may
            # take it back
            self.counters.stream_gaps += 1
            self.log(f"{self.name}: the setpoint stream was silent for {now - self._last_setpoint_s:.1f} s")
        self._last_setpoint_s = now
        self.last_setpoint_wall_s = time.perf_counter()  # for latency measurements
        if cmd_wall is not None:
            self.counters.command_to_setpoint_s.append(self.last_setpoint_wall_s - cmd_wall)

    def command_velocity(self, vel_ned_mps: np.ndarray, send_now: bool = False,
                         input_wall_s: float | None = None) -> None:
        """Set the streamed velocity; `send_now` sends it at once instead of at the next period
        (the setpoint follows the decision without waiting). `input_wall_s`: perf_counter() time
        the decision's inputs were read, for the sensor-to-setpoint latency counter."""
        with self._lock:
            self._cmd_vel = np.asarray(vel_ned_mps, dtype=float).copy()
            self._cmd_time_s = self.clock.now()
            self._cmd_wall_s = input_wall_s
        if send_now and self._streaming:
            # sent from the caller's thread: handing it to the I/O loop would cost a GIL
            # hand-over (up to the 5 ms switch interval). The periodic stream is the backstop:
            # quiet while fresh commands arrive on time, it keeps setpoints flowing if they stop
            now = self.clock.now()
            try:
                self._send_setpoint(now)
            except OSError as e:
                self.log(f"{self.name}: link write error: {e}")
            self._next_sp_s = now + TRIGGERED_BACKSTOP / self.settings.setpoint_rate_hz

    # ------------------------------------------------------------------ commands
    def command(self, command: int, *params: float, timeout_s: float | None = None,
                retry_rejected: bool = True) -> None:
        """COMMAND_LONG, waiting for its COMMAND_ACK; raises CommandRefused or LinkTimeout.

        Sent again (bounded by ack_attempts) when no ACK comes or the autopilot answers
        TEMPORARILY_REJECTED ("try again later"); every command we send is idempotent."""
        s = self.settings
        name = command_name(command)
        timeout_s = s.ack_timeout_s if timeout_s is None else timeout_s
        rejected = False
        for attempt in range(s.ack_attempts):
            if attempt:
                self.counters.command_retries += 1
            with self._ack_cond:
                gen = self._acks.get(command, (0, 0))[0]
            self._send_command(command, params, confirmation=attempt)
            result = self._wait_ack(command, gen, timeout_s)
            if result is None:
                continue
            if result == M.MAV_RESULT_ACCEPTED:
                return
            if result == M.MAV_RESULT_TEMPORARILY_REJECTED and retry_rejected:
                rejected = True
                self.clock.sleep(0.5)
                continue
            raise CommandRefused(self.name, name, result_name(result), self._recent_statustext())
        if rejected:
            raise CommandRefused(self.name, name, "MAV_RESULT_TEMPORARILY_REJECTED", self._recent_statustext())
        raise LinkTimeout(f"{self.name}: no COMMAND_ACK for {name} after {s.ack_attempts} attempts "
                          f"of {timeout_s:g} s")

    def _send_command(self, command: int, params, confirmation: int = 0) -> None:
        """One COMMAND_LONG, its params padded to 7; not waiting for the ACK."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self._send("command_long_send", self.sysid, self.compid, command, min(confirmation, 255), *p)

    def _wait_ack(self, command: int, gen: int, timeout_s: float) -> int | None:
        deadline = self.clock.now() + timeout_s
        with self._ack_cond:
            while True:
                g, result = self._acks.get(command, (0, 0))
                if g > gen and result != M.MAV_RESULT_IN_PROGRESS:
                    return result
                remaining = deadline - self.clock.now()
                if remaining <= 0:
                    return None
                self._ack_cond.wait(self.clock.wall(remaining))

    def _recent_statustext(self, within_s: float = 3.0) -> str:
        now = self.clock.now()
        texts = [t for (ts, _, t) in self.counters.statustexts if now - ts <= within_s]
        return texts[-1] if texts else ""

    def _wait_vehicle_time(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait until `predicate` holds or `timeout_s` of the autopilot's time has passed (its boot
        time, from its messages) and as much of the bridge's; False if it timed out. A lockstep
        SITL on a busy machine can run slower than the bridge's clock, and a timeout on the
        bridge's clock alone would fail a vehicle that is merely slow. Bounded by
        VEHICLE_TIME_SLACK times `timeout_s` of the bridge's clock."""
        start, boot0 = self.clock.now(), self._boot_s
        while not predicate():
            elapsed = self.clock.now() - start
            vehicle_elapsed = self._boot_s - boot0  # negative after a reboot: the bound ends it
            if elapsed > timeout_s * VEHICLE_TIME_SLACK or (elapsed > timeout_s and vehicle_elapsed > timeout_s):
                return False
            self.clock.sleep(0.05)
        return True

    def _wait_for(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        if not self._wait_vehicle_time(predicate, timeout_s):
            raise LinkTimeout(f"{self.name}: {what} not reached within {timeout_s:g} s of the autopilot's time")

    def set_mode(self, mode: str) -> None:
        self.command(M.MAV_CMD_DO_SET_MODE, *self.flavour.mode_params(mode))
        self._wait_for(lambda: self._mode == mode, 5.0, f"mode {mode} in HEARTBEAT")

    def request_streams(self, wait: bool = True) -> None:
        """SET_MESSAGE_INTERVAL for every stream the bridge needs; wait=False sends them once
        without waiting for the ACKs (asking again while supervising a silent vehicle)."""
        fast_us = 1e6 / self.settings.telemetry_rate_hz
        for msg_id, interval_us in ((M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, fast_us),
                                    (M.MAVLINK_MSG_ID_ATTITUDE, 1e6 / ATTITUDE_RATE_HZ),
                                    # not LOCAL_POSITION_NED: each vehicle's own EKF origin; the
                                    # shared frame comes from GLOBAL_POSITION_INT
                                    (M.MAVLINK_MSG_ID_SYS_STATUS, 1e6),
                                    (M.MAVLINK_MSG_ID_SYSTEM_TIME, 1e6)):
            if wait:
                self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)
            else:
                try:
                    self._send_command(M.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us))
                except OSError as e:
                    self.log(f"{self.name}: link write error: {e}")

    def wait_position(self) -> None:
        if not self.clock.wait(self._position_seen, self.settings.position_timeout_s):
            raise LinkTimeout(f"{self.name}: no GLOBAL_POSITION_INT within {self.settings.position_timeout_s:g} s "
                              "(the autopilot has no position estimate yet)")

    def arm(self) -> None:
        """Arm, retrying a bounded number of times while the autopilot refuses (EKF not ready)."""
        s = self.settings
        for attempt in range(1, s.arm_attempts + 1):
            try:
                # arm() has its own, slower retry for an autopilot that is not ready yet
                self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, retry_rejected=False)
            except CommandRefused as e:
                if attempt == s.arm_attempts:
                    raise
                self.log(f"{self.name}: arming refused ({e.result}{': ' + e.reason if e.reason else ''}); "
                         f"retry {attempt}/{s.arm_attempts - 1} in {s.arm_retry_s:g} s")
                self._wait_vehicle_time(lambda: False, s.arm_retry_s)  # its EKF needs its seconds
                continue
            self._wait_for(lambda: self._armed, 5.0, "armed state in HEARTBEAT")
            return

    def takeoff(self, altitude_m: float) -> None:
        if self.flavour.takeoff_alt_amsl:  # PX4: AMSL altitude, NaN = here, current yaw
            nan = math.nan
            self.command(M.MAV_CMD_NAV_TAKEOFF, -1, 0, 0, nan, nan, nan, self._home_amsl_m + altitude_m)
        else:
            self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude_m)
        try:
            self._wait_for(lambda: self._alt_rel_m >= 0.95 * altitude_m, self.settings.takeoff_timeout_s,
                           f"take-off altitude {altitude_m:g} m")
        except LinkTimeout as e:  # where it got to says why: not climbing, or climbing slowly
            raise LinkTimeout(f"{e} (at {self._alt_rel_m:.1f} m above home, mode {self._mode}, "
                              f"{'armed' if self._armed else 'disarmed'})") from None

    def start_setpoints(self) -> None:
        """Start the setpoint stream at zero velocity and enter the velocity-following mode
        (PX4: after the warm-up it needs). Also the way back in after PX4's offboard-loss HOLD."""
        self.command_velocity(np.zeros(3))
        self._streaming = True
        self._io.call_soon(self._restart_stream)
        if self.flavour is PX4:
            deadline = self.clock.now() + self.settings.offboard_warmup_s
            while self.clock.now() < deadline:  # keep the zero command fresh while PX4 warms up
                self.command_velocity(np.zeros(3))
                self.clock.sleep(0.1)
            self.set_mode("OFFBOARD")

    def prepare_flight(self, altitude_m: float) -> None:
        self.request_streams()
        self.wait_position()
        if self.flavour is ARDUPILOT:
            self.set_mode("GUIDED")
        self.arm()
        self.takeoff(altitude_m)
        self.start_setpoints()

    def announce(self, text: str, severity: int = M.MAV_SEVERITY_NOTICE) -> None:
        """A STATUSTEXT from the bridge on this vehicle's link: the autopilot routes it on to its
        other links (a GCS shows it), a router or MAVProxy passes it on too. 50 characters."""
        try:
            self._send("statustext_send", severity, text.encode()[:50])
        except OSError as e:
            self.log(f"{self.name}: link write error: {e}")

    def stop_setpoints(self) -> None:
        """Stop streaming (the autopilot's own mode, or its pilot, has the vehicle now)."""
        self._streaming = False
        self._last_setpoint_s = None

    def return_to_launch(self) -> None:
        # the zero-velocity stream runs until the autopilot has taken the command: stopping it
        # first would let PX4's offboard-loss failsafe race the RTL on a slow link
        try:
            if self.flavour is PX4:
                self.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
            else:
                self.set_mode("RTL")
        finally:
            self._streaming = False

    def land(self, wait: bool = True) -> None:
        try:  # as in return_to_launch: keep streaming zero until LAND is accepted
            if self.flavour is PX4:
                nan = math.nan
                self.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, nan, nan, nan, nan)
            else:
                self.set_mode(self.flavour.land_mode)
        finally:
            self._streaming = False
        if wait:
            self.wait_disarmed()

    def wait_disarmed(self, timeout_s: float | None = None) -> None:
        """Wait (bounded) for the vehicle to land and disarm, after LAND or RTL."""
        self._wait_for(lambda: not self._armed, timeout_s or self.settings.land_timeout_s, "landed and disarmed")

"""Telemetry logs in the format MAVProxy and QGroundControl write (.tlog): every MAVLink message,
in and out, as its raw bytes after a big-endian uint64 of its time in microseconds since the
Unix epoch. pymavlink reads them (`mavutil.mavlink_connection("x.tlog")`, `mavlogdump.py`), and
so do MAVExplorer, QGroundControl's replay and the log analysers built on pymavlink.

TlogWriter writes one; read_tlogs and replay read them back."""

from __future__ import annotations

import struct
import threading
import time
from pathlib import Path
from typing import Callable, Iterator

from gasswarm.mavlink.dialect import mavlink, mavutil

FLUSH_EVERY_S = 1.0  # a crash of the bridge loses at most this much of the log
REPLAY_SYSID = 254  # a replay announces itself as a GCS of this sysid (not the bridge's 255)


class TlogWriter:
    """Appends messages to one .tlog; safe to call from the I/O loop and the control threads."""

    def __init__(self, path: Path, wall_clock: Callable[[], float] = time.time) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._lock = threading.Lock()
        self._clock = wall_clock
        self._flushed_s = wall_clock()
        self.messages = 0

    def write(self, msgbuf: bytes) -> None:
        """One message's bytes as sent or received (a signed one keeps its signature)."""
        now = self._clock()
        with self._lock:
            if self._file.closed:
                return
            self._file.write(struct.pack(">Q", int(now * 1e6)) + bytes(msgbuf))
            self.messages += 1
            if now - self._flushed_s >= FLUSH_EVERY_S:
                self._file.flush()
                self._flushed_s = now

    def close(self) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.close()


def read_tlog(path: Path) -> Iterator:
    """The messages of one .tlog in order, each with its log time in `_timestamp` (s)."""
    log = mavutil.mavlink_connection(str(path), robust_parsing=True)
    try:
        while True:
            msg = log.recv_msg()
            if msg is None:
                return
            if msg.get_type() != "BAD_DATA":
                yield msg
    finally:
        log.close()


def read_tlogs(paths: list[Path]) -> list:
    """The messages of several .tlogs merged by log time."""
    msgs = [m for p in paths for m in read_tlog(p)]
    msgs.sort(key=lambda m: m._timestamp)
    return msgs


class ReplayRefused(RuntimeError):
    """The endpoint already hears one of the vehicles a replay would play: it would be there twice."""


# what vehicles report and no autopilot takes as input: a replay sends these and nothing else
# (an "unaddressed" rule let GPS_INPUT, HIL_GPS, VISION_POSITION_ESTIMATE, ADSB_VEHICLE and
# LANDING_TARGET through, and SYSTEM_TIME sets ArduPilot's clock)
TELEMETRY = frozenset({
    "HEARTBEAT", "SYS_STATUS", "GPS_RAW_INT", "GPS2_RAW", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE",
    "ATTITUDE_QUATERNION", "VFR_HUD", "BATTERY_STATUS", "STATUSTEXT", "EXTENDED_SYS_STATE", "HOME_POSITION",
    "NAMED_VALUE_FLOAT", "NAMED_VALUE_INT", "RC_CHANNELS", "SERVO_OUTPUT_RAW", "NAV_CONTROLLER_OUTPUT",
    "MISSION_CURRENT", "ALTITUDE", "ESTIMATOR_STATUS", "VIBRATION", "WIND", "EKF_STATUS_REPORT", "POWER_STATUS",
    "RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_PRESSURE", "AHRS", "AHRS2", "HWSTATUS"})


def is_telemetry(msg, ground_stations: set[int]) -> bool:
    """A vehicle's own report (TELEMETRY), not from a ground station."""
    return msg.get_srcSystem() not in ground_stations and msg.get_type() in TELEMETRY


def replay(paths: list[Path], to: str, speed: float = 1.0, skip_sysids: tuple[int, ...] = (),
           with_commands: bool = False, check_s: float = 2.0,
           sleep: Callable[[float], None] = time.sleep, clock: Callable[[], float] = time.monotonic,
           log: Callable[[str], None] = print) -> int:
    """Send the logged messages to `to` (a pymavlink connection string, e.g.
    udpout:127.0.0.1:14550) at `speed` times their logged pace. Telemetry only (is_telemetry:
    the vehicles' reports; the ground stations' messages, `skip_sysids` (the bridge's own), and
    everything addressed or taken as input are left out) unless `with_commands`: a replay must
    not fly anything. First it announces itself
    as a GCS (one HEARTBEAT) and listens `check_s` seconds, and it goes on listening while it
    plays: a HEARTBEAT from a sysid it plays means that vehicle is alive there (ReplayRefused).
    Returns the count sent."""
    if not speed > 0:
        raise ValueError(f"speed {speed!r}: must be > 0")
    logged = read_tlogs(paths)
    if with_commands:
        msgs = logged
    else:
        stations = {m.get_srcSystem() for m in logged if m.get_type() == "HEARTBEAT" and m.type == mavlink.MAV_TYPE_GCS}
        stations |= set(skip_sysids)
        msgs = [m for m in logged if is_telemetry(m, stations)]
    if not msgs:
        return 0
    played = {m.get_srcSystem() for m in msgs}
    out = mavutil.mavlink_connection(to, source_system=REPLAY_SYSID)
    try:
        out.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        end = clock() + check_s
        while clock() < end:
            _check_alive(out, played, to)
            sleep(0.05)
        t0_log, t0 = msgs[0]._timestamp, clock()
        for m in msgs:
            wait = (m._timestamp - t0_log) / speed - (clock() - t0)
            if wait > 0:
                sleep(wait)
            _check_alive(out, played, to)
            out.write(m.get_msgbuf())
    finally:
        out.close()
    log(f"replayed {len(msgs)} messages from {len(paths)} log(s) to {to}")
    return len(msgs)


def _check_alive(out, played: set[int], to: str) -> None:
    """Read what the endpoint sent (without waiting): a HEARTBEAT of a played sysid ends it."""
    while True:
        m = out.recv_match(blocking=False)
        if m is None:
            return
        if m.get_type() == "HEARTBEAT" and m.get_srcSystem() in played and m.type != mavlink.MAV_TYPE_GCS:
            raise ReplayRefused(f"replay --to {to}: sysid {m.get_srcSystem()} is alive there (its HEARTBEAT was "
                                f"heard): replaying its log would put a second vehicle {m.get_srcSystem()} on that "
                                "network. Replay to a ground station of its own")

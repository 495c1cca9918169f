"""LinkTransport: the connection to the autopilot: open, close, reconnect a TCP link that broke (SITL
restarting), read the socket on the shared I/O loop (or a thread, for serial) and write to it.

A part of MavlinkVehicle (bridge/link/mavlink_vehicle.py), whose __init__ holds the state
every part shares."""

from __future__ import annotations

import threading


from gasswarm.bridge.link.loop_thread import LoopError, LoopThread
from gasswarm.bridge.link.settings import GCS_COMPONENT
from gasswarm.bridge.link.vehicle_link import LinkError, LinkTimeout
from gasswarm.mavlink.dialect import mavutil

READ_WAIT_S = 0.05  # a serial reader thread's longest wait, so it notices close()
UDP_BATCH = 64  # datagrams read per wake-up at most: one busy link must not starve the others
RECONNECT_PAUSE_S = 1.0  # wall seconds between reconnect rounds (each: connect_tries attempts)


class LinkTransport:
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
        if self._tlog is not None:  # pymavlink calls it with each message it has packed and sent
            self._conn.mav.set_send_callback(self._logged_sent)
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
        if self._tlog is not None:
            self._tlog.close()

    def _logged_sent(self, msg) -> None:
        self._tlog.write(msg.get_msgbuf())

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

    def _unsigned(self, mav, msg_id: int) -> bool:
        """pymavlink asks whether to accept an unsigned (or badly signed) message: never."""
        self.counters.unsigned_rejected += 1
        return False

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

    def write_raw(self, buf: bytes) -> None:
        """A message from elsewhere (a GCS's, through the relay) onto this link as it came,
        its signature too."""
        with self._send_lock:
            try:
                self._conn.write(buf)
            except OSError as e:
                self.log(f"{self.name}: link write error: {e}")
                return
        if self._tlog is not None:
            self._tlog.write(buf)

    def _send(self, fn_name: str, *args) -> None:
        with self._send_lock:
            getattr(self._conn.mav, fn_name)(*args)

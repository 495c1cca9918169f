"""LinkTransport: the connection to the autopilot: open, close, reconnect a TCP link that broke (SITL
restarting), read the socket on the shared I/O loop (or a thread, for serial) and write to it.

A part of MavlinkVehicle (bridge/link/mavlink_vehicle.py), whose __init__ holds the state
every part shares."""

from __future__ import annotations

import socket
import threading
import time

from gasswarm.bridge.link.loop_thread import LoopError, LoopThread
from gasswarm.bridge.link.vehicle_link import LinkError, LinkTimeout
from gasswarm.mavlink.dialect import mavutil

REPIN_AFTER_S = 5.0  # a UDP vehicle silent this long may be heard again from another address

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
                                                    source_component=s.gcs_compid, retries=s.connect_tries,
                                                    reconnect_delay=s.connect_retry_wall_s, autoreconnect=False)
        except (OSError, ValueError) as e:
            raise LinkError(f"{self.name}: cannot open {self.connection!r}: {e}") from None
        if self._tlog is not None:  # pymavlink calls it with each message it has packed and sent
            self._conn.mav.set_send_callback(self._logged_sent)
        if s.signing_key is not None:  # what it sends; what it hears, SignatureCheck (link/telemetry.py)
            # its own link id: bridges of one swarm share the GCS sysid, and a router hands each
            # vehicle all their heartbeats, so their streams (link id, sysid, compid) must differ
            self._conn.setup_signing(s.signing_key, sign_outgoing=True, link_id=self.sysid & 0xFF)
        if isinstance(self._conn, mavutil.mavudp):
            # pymavlink's udpin sends to every address that ever wrote to it, and reads from
            # any: here nothing is sent until the vehicle is heard, and then only to it
            self._conn.clients.clear()
            if not self._conn.udp_server:
                host, port = self._conn.destination_addr
                self._udp_from = (socket.gethostbyname(host), port)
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

    def _on_readable(self) -> None:
        """The socket has data (I/O loop): read what is there, decode it, keep the state.
        Whole chunks are parsed at once: pymavlink's recv_match reads a TCP stream a few bytes
        at a time, two system calls and a loop per message."""
        conn = self._conn
        if isinstance(conn, mavutil.mavudp):
            self._on_datagrams(conn)
            return
        try:
            data = conn.port.recv(65536)
        except BlockingIOError:
            return
        except OSError as e:
            self._lost_tcp(e)
            return
        if not data:  # the autopilot closed the connection
            self._lost_tcp(ConnectionResetError("connection closed by the autopilot"))
            return
        for msg in self._parser.parse_buffer(data) or ():
            self._on_message(msg)

    def _on_datagrams(self, conn) -> None:
        """UDP: from the vehicle's address only, once it is known (udpout: where it was sent;
        udpin: where its first HEARTBEAT came from). A datagram from elsewhere is dropped unread,
        so a flood costs a recvfrom each, and no stranger receives the setpoints."""
        for _ in range(UDP_BATCH):
            try:
                data, addr = conn.port.recvfrom(65536)
            except BlockingIOError:
                return
            except OSError as e:  # a UDP error (ICMP unreachable) is not the end of the link
                self.log(f"{self.name}: link read error: {e}")
                return
            pinned = self._udp_from
            if pinned is not None and addr != pinned and not (
                    conn.udp_server and self.seconds_since_heartbeat > REPIN_AFTER_S):
                self.counters.foreign_address += 1
                continue
            self._vehicle_heard = False
            for msg in self._parser.parse_buffer(data) or ():
                self._on_message(msg)
            if self._vehicle_heard and addr != pinned and conn.udp_server:
                # the first to send its HEARTBEAT (signed, with signing) has the link: named in the
                # log, so an operator sees who that was
                was = f" (was {pinned[0]}:{pinned[1]}, silent for {REPIN_AFTER_S:g} s)" if pinned else ""
                self.log(f"{self.name}: the vehicle is now heard from {addr[0]}:{addr[1]}: this link hears and "
                         f"sends to that address only{was}")
                self._udp_from = addr
                conn.clients.clear()
                conn.clients.add(addr)
                conn.clients_last_alive[addr] = time.time()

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
                data = self._conn.recv()
            except (OSError, ValueError) as e:  # a port error must not kill the reader
                self.log(f"{self.name}: link read error: {e}")
                self._closed.wait(0.1)
                continue
            if not data:
                self._closed.wait(READ_WAIT_S / 10)
                continue
            for msg in self._parser.parse_buffer(bytes(data)) or ():
                self._on_message(msg)

    def send_as(self, msg, src_system: int, src_component: int) -> bytes:
        """A message packed anew under another system's ids and sent on this link, signed with
        the link's key when it has one (a GCS's command through the relay, the companion
        computer's shared reading): no frame goes onto a signed link unsigned. Returns its bytes."""
        with self._send_lock:
            mav = self._conn.mav
            ids = mav.srcSystem, mav.srcComponent
            mav.srcSystem, mav.srcComponent = src_system, src_component
            try:
                buf = msg.pack(mav)
            finally:
                mav.srcSystem, mav.srcComponent = ids
            mav.seq = (mav.seq + 1) % 256
            try:
                self._conn.write(buf)
            except OSError as e:
                self.log(f"{self.name}: link write error: {e}")
        if self._tlog is not None:
            self._tlog.write(buf)
        return bytes(buf)

    def _send(self, fn_name: str, *args) -> None:
        with self._send_lock:
            getattr(self._conn.mav, fn_name)(*args)

"""Loopback sockets for the mock autopilot, SITL-like: a TCP server (ArduPilot's SERIAL0) or a
UDP endpoint that sends to a fixed port (PX4's offboard API link). Non-blocking, for one selector."""

from __future__ import annotations

import selectors
import socket
from typing import Callable

from gasswarm.mavlink.dialect import mavlink
from gasswarm.mavlink.signing import UNSIGNED, SignatureCheck

Handler = Callable[[object], None]


class InputGuard:
    """One endpoint's input checks: with a signing key, unsigned and wrongly signed messages
    are rejected (and counted) before the vehicle sees them. The signature is checked before a
    stream's timestamp is kept, as ArduPilot's MAVLink library does: pymavlink keeps it first,
    so through a router one bridge's frames (another key, the same stream) locked out the next."""

    def __init__(self, key: bytes | None = None) -> None:
        self.key = key
        self.signatures = None if key is None else SignatureCheck(lambda sysid: key)
        self.bad_data = 0
        self.accepted: dict[str, int] = {}  # messages handed to the vehicle, by type (fuzz campaign)

    def parser(self) -> "mavlink.MAVLink":
        p = mavlink.MAVLink(None)
        p.robust_parsing = True  # garbage on the wire becomes BAD_DATA, not an exception
        return p

    @property
    def unsigned_rejected(self) -> int:
        return 0 if self.signatures is None else self.signatures.refused[UNSIGNED]

    @property
    def bad_signature(self) -> int:
        return 0 if self.signatures is None else sum(n for why, n in self.signatures.refused.items() if why != UNSIGNED)

    def dispatch(self, parser, data: bytes, handler: Handler) -> None:
        for msg in parser.parse_buffer(data) or ():
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self.bad_data += 1
            elif self.signatures is None or self.signatures.check(msg) is None:
                self.accepted[kind] = self.accepted.get(kind, 0) + 1
                handler(msg)

    def stats(self) -> dict:
        return {"unsigned_rejected": self.unsigned_rejected, "bad_signature": self.bad_signature,
                "bad_data": self.bad_data, "accepted": dict(sorted(self.accepted.items()))}


class TcpServerEndpoint:
    """Listens on host:port; every connected client receives everything sent."""

    def __init__(self, host: str, port: int, guard: InputGuard | None = None) -> None:
        self.guard = guard or InputGuard()
        self.address = (host, port)
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind(self.address)
        self.listener.listen(4)
        self.listener.setblocking(False)
        self.clients: dict[socket.socket, object] = {}
        self._sel: selectors.BaseSelector | None = None
        self._handler: Handler | None = None

    @property
    def connection_string(self) -> str:
        return f"tcp:{self.address[0]}:{self.address[1]}"

    def register(self, sel: selectors.BaseSelector, handler: Handler) -> None:
        self._sel, self._handler = sel, handler
        sel.register(self.listener, selectors.EVENT_READ, self._accept)

    def _accept(self) -> None:
        try:
            conn, _ = self.listener.accept()
        except BlockingIOError:
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.setblocking(False)
        self.clients[conn] = self.guard.parser()
        self._sel.register(conn, selectors.EVENT_READ, lambda c=conn: self._read(c))

    def _read(self, conn: socket.socket) -> None:
        try:
            data = conn.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(conn)
            return
        self.guard.dispatch(self.clients[conn], data, self._handler)

    def _drop(self, conn: socket.socket) -> None:
        self.clients.pop(conn, None)
        try:
            self._sel.unregister(conn)
        except (KeyError, ValueError):
            pass
        conn.close()

    def drop_clients(self) -> None:
        for conn in list(self.clients):
            self._drop(conn)

    def send(self, buf: bytes) -> None:
        for conn in list(self.clients):
            try:
                conn.sendall(buf)
            except (BlockingIOError, InterruptedError):
                pass  # a client that cannot keep up loses this message, as on a radio link
            except OSError:
                self._drop(conn)

    def close(self) -> None:
        for conn in list(self.clients):
            self._drop(conn)
        self.listener.close()


class UdpEndpoint:
    """Bound to host:local_port; sends to host:remote_port and to every peer that wrote to it."""

    def __init__(self, host: str, local_port: int, remote_port: int, guard: InputGuard | None = None) -> None:
        self.guard = guard or InputGuard()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, local_port))
        self.sock.setblocking(False)
        self.remote = (host, remote_port)
        self.peers: dict[tuple, object] = {self.remote: self.guard.parser()}
        self._handler: Handler | None = None

    @property
    def connection_string(self) -> str:
        return f"udpin:{self.remote[0]}:{self.remote[1]}"

    def register(self, sel: selectors.BaseSelector, handler: Handler) -> None:
        self._handler = handler
        sel.register(self.sock, selectors.EVENT_READ, self._read)

    def _read(self) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable from a peer not listening yet
                return
            parser = self.peers.get(addr)
            if parser is None:
                parser = self.peers[addr] = self.guard.parser()
            self.guard.dispatch(parser, data, self._handler)

    def send(self, buf: bytes) -> None:
        for addr in list(self.peers):
            try:
                self.sock.sendto(buf, addr)
            except OSError:
                pass  # nobody listening there (yet): UDP drops it, as PX4's link does

    def close(self) -> None:
        self.sock.close()

"""GcsRelay: ground stations beside the bridge. Every vehicle's telemetry goes to each GCS the
config names, and what a GCS sends goes to the vehicle it addresses, if it may.

A GCS output is a door, and only the operator's stations come through it:
- **who**: with `key` (signed auth, the default when the vehicles' links are signed) every frame
  must carry a MAVLink 2 signature of that key (and come from `allow_from` when it lists any);
  without (address auth, unsigned setups only) only the addresses the config writes out
  (`allow_from`; a udpout output's own GCS). A udpout socket is connected to its GCS, so the
  kernel drops everything else; a udpin output admits at most `max_clients`, one address per
  GCS identity while it is heard, each dropped after `client_timeout_s` of silence. What is not
  admitted receives nothing, not even telemetry;
- **what**: only the groups of messages a GCS needs to take a vehicle over
  (mavlink/gcs_messages.py), addressed to one vehicle this bridge flies, never from a sysid of
  the swarm's vehicles;
- **how much**: `rate_hz` frames a second per client; for sources not admitted, a budget per IP
  address and one for all (admission.py; signed auth must read a frame to check it, and reads
  nothing that cannot be signed); a flood costs a recvfrom each.
A frame that passes is packed anew and signed with that vehicle's link key (`send_as`), so no
unsigned frame goes onto a signed link. With signed auth the telemetry is signed with the GCS
key too, or a GCS with signing set up would reject the vehicles' own signatures.

It all runs on a thread of its own: its work, a flood's included, never waits in line with the
links' I/O loop that streams the setpoints (the I/O loop only appends to a queue)."""

from __future__ import annotations

import collections
import socket
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

from gasswarm.bridge.gcs.admission import Clients, StrangerBudget
from gasswarm.mavlink.gcs_messages import DEFAULT_GROUPS, KEEP_ALIVE, MessagePolicy, target_of
from gasswarm.bridge.gcs.refusals import Refusals
from gasswarm.core.address_list import AddressList
from gasswarm.bridge.link.loop_thread import LoopError, LoopThread
from gasswarm.bridge.link.vehicle_link import LinkError
from gasswarm.mavlink.dialect import enable_signing, mavlink
from gasswarm.mavlink.signing import SignatureCheck

UDP_BATCH = 64  # datagrams read per wake-up at most
FLUSH_S = 0.02  # telemetry goes out this often (wall s): the I/O loop never sends for the relay
QUEUE_LIMIT = 20_000  # vehicle messages waiting at most; beyond, the oldest are dropped (counted)
SIGNED_FLAG = mavlink.MAVLINK_IFLAG_SIGNED


class VehicleDoor(Protocol):
    """What the relay needs of a vehicle's link: its autopilot's flavour (None until heard), and
    a message sent on it under the GCS's ids."""

    flavour: object

    def send_as(self, msg, src_system: int, src_component: int) -> bytes: ...


@dataclass(frozen=True)
class RelaySettings:
    outputs: tuple[str, ...]
    key: bytes | None = None  # signed auth: every frame signed with this key
    allow_from: tuple[str, ...] = ()  # address auth: ADDRESS, ADDRESS:PORT or A.B.C.D/N
    forward: tuple[str, ...] = DEFAULT_GROUPS
    max_clients: int = 4  # per udpin output
    client_timeout_s: float = 10.0
    rate_hz: float = 20.0
    swarm_sysids: frozenset[int] = field(default_factory=frozenset)  # no GCS may claim one


class _Output:
    def __init__(self, spec: str, sock: socket.socket, clients: Clients, fixed: tuple[str, int] | None) -> None:
        self.spec, self.sock, self.clients, self.fixed = spec, sock, clients, fixed


class GcsRelay:
    def __init__(self, settings: RelaySettings, log: Callable[[str], None] = print,
                 wall_clock: Callable[[], float] = time.monotonic) -> None:
        self.settings, self.log, self._wall = settings, log, wall_clock
        self.policy = MessagePolicy(settings.forward)
        self.allow = AddressList(settings.allow_from)
        self.refusals = Refusals(log, wall_clock)
        self._signatures = None if settings.key is None else SignatureCheck(lambda sysid: settings.key)
        self._signer = None
        if settings.key is not None:
            self._signer = mavlink.MAVLink(None)
            enable_signing(self._signer, settings.key)
        self._strangers = StrangerBudget(wall_clock())
        self._links: dict[int, VehicleDoor] = {}
        self._outputs: list[_Output] = []
        self._queue: collections.deque = collections.deque()
        self._loop: LoopThread | None = None
        self.to_gcs = 0  # messages sent to ground stations (each GCS counts)
        self.to_vehicles = 0
        self.datagrams = 0
        self.queue_dropped = 0

    # ------------------------------------------------------------------ set-up
    def open(self) -> None:
        """Open every output (udpout: connected to its GCS; udpin: waits for GCSs to call in)."""
        s = self.settings
        try:
            for spec in s.outputs:
                kind, host, port = spec.split(":")
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sock.setblocking(False)
                clients = Clients(s.max_clients, s.client_timeout_s, s.rate_hz, self._wall)
                fixed = None
                if kind == "udpout":
                    fixed = (socket.gethostbyname(host), int(port))
                    sock.connect(fixed)  # its own address towards the GCS, and only the GCS heard
                    clients.fix(fixed)
                else:
                    sock.bind((host, int(port)))
                self._outputs.append(_Output(spec, sock, clients, fixed))
        except OSError as e:  # a udpin port in use, a host that does not resolve
            self.close()
            raise LinkError(f"gcs.outputs {spec!r}: cannot open it: {e}") from None
        self._loop = LoopThread("gcs", log=self.log)
        self._loop.call(self._watch)
        auth = "signed (gcs.signing)" if s.key is not None else f"addresses {', '.join(s.allow_from) or 'of udpout outputs'}"
        self.log(f"GCS relay: {', '.join(s.outputs)}; commands from {auth}, forwarding {', '.join(s.forward)}")

    def attach(self, sysid: int, link: VehicleDoor) -> None:
        self._links[sysid] = link

    def close(self) -> None:
        """What is queued still goes out (the HEARTBEAT that told the bridge of a hand-over is
        the one that tells the GCS), then the sockets close."""
        if self._loop is not None:
            try:
                self._loop.call(self._unwatch)
                self._loop.call(self._send_queued)
            except LoopError as e:  # the loop is gone already: nothing left to unwatch
                self.log(f"GCS relay: {e}")
            self._loop.close()
            self._loop = None
        for out in self._outputs:
            out.sock.close()  # kept in the list: stats() still counts its clients

    def _watch(self) -> None:
        for out in self._outputs:
            self._loop.add_reader(out.sock.fileno(), lambda o=out: self._on_readable(o))
        self._loop.call_later(FLUSH_S, self._flush)

    def _unwatch(self) -> None:
        for out in self._outputs:
            self._loop.remove_reader(out.sock.fileno())

    # ------------------------------------------------------------------ vehicles -> GCS
    def from_vehicle(self, msg) -> None:
        """One message of a vehicle (called on the links' I/O loop): queued, sent from the
        relay's own thread."""
        if len(self._queue) >= QUEUE_LIMIT:
            self._queue.popleft()
            self.queue_dropped += 1
        self._queue.append(msg)

    def _flush(self) -> None:
        try:
            self._send_queued()
        finally:
            if self._loop is not None:
                self._loop.call_later(FLUSH_S, self._flush)

    def _send_queued(self) -> None:
        targets = []
        for out in self._outputs:
            out.clients.expire()
            targets += [(out, addr) for addr in out.clients.addresses()]
        while self._queue:
            msg = self._queue.popleft()
            if not targets:
                continue
            buf = self._signed(msg) if self._signer is not None else msg.get_msgbuf()
            for out, addr in targets:
                try:
                    out.sock.send(buf) if out.fixed is not None else out.sock.sendto(buf, addr)
                    self.to_gcs += 1
                except OSError:  # no GCS there yet (udpout to a closed port): the next one tries again
                    pass

    def _signed(self, msg) -> bytes:
        """The vehicle's message signed with the GCS key, under the vehicle's own ids."""
        s = self._signer
        s.srcSystem, s.srcComponent = msg.get_srcSystem(), msg.get_srcComponent()
        buf = msg.pack(s)
        s.seq = (s.seq + 1) % 256
        return buf

    # ------------------------------------------------------------------ GCS -> vehicles
    def _on_readable(self, out: _Output) -> None:
        for _ in range(UDP_BATCH):
            try:
                data, addr = out.sock.recvfrom(65536)
            except BlockingIOError:
                return
            except OSError:  # ICMP port unreachable on a udpout socket whose GCS is not up yet
                continue
            self.datagrams += 1
            self._admit(out, data, addr)

    def _admit(self, out: _Output, data: bytes, addr: tuple[str, int]) -> None:
        now = self._wall()
        client = out.clients.get(addr)
        if client is None:
            by_address = self._signatures is None or bool(self.allow.entries)  # address auth, or signed with allow_from
            if by_address and not self.allow.admits(addr):
                self.refusals.refuse(addr, "not_allowed", "a datagram")
                return
            if self._signatures is not None and not (len(data) > 2 and data[0] == 0xFD and data[2] & SIGNED_FLAG):
                self.refusals.refuse(addr, "unsigned", "a datagram")  # cannot be signed: not worth a budget
                return
            parser = mavlink.MAVLink(None)  # a stranger's datagram alone: no state kept for it
            parser.robust_parsing = True
        else:
            parser = client.parser
        for msg in parser.parse_buffer(data) or ():
            # every frame costs a token: its client's, or its address's and all strangers' (a
            # datagram holds up to ~70 commands)
            if not (client.bucket.allow(now) if client is not None else self._strangers.allow(addr[0], now)):
                self.refusals.refuse(addr, "rate", "a frame")
                return
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self.refusals.refuse(addr, "bad_data")
                continue
            if self._signatures is not None:
                why = self._signatures.check(msg)
                if why is not None:
                    self.refusals.refuse(addr, why, kind)
                    continue
            identity = (msg.get_srcSystem(), msg.get_srcComponent())
            if identity[0] in self.settings.swarm_sysids:
                self.refusals.refuse(addr, "spoofed_vehicle", f"{kind} claiming sysid {identity[0]}")
                continue
            if client is None:
                why = out.clients.claim(identity, addr, now) if self._signatures is not None else None
                client = out.clients.admit(addr) if why is None else None
                if client is None:
                    self.refusals.refuse(addr, why or "clients_full", kind)
                    return
                client.identity = identity
                self.log(f"GCS relay: {addr[0]}:{addr[1]} admitted on {out.spec} (sysid {identity[0]})")
            client.heard_s = now
            link = self._links.get(target_of(msg))
            why = self.policy.refuse(msg, getattr(link, "flavour", None))
            if why == KEEP_ALIVE:
                continue
            if why is None and link is None:
                why = "unroutable"
            if why is not None:
                self.refusals.refuse(addr, why, f"{kind} to sysid {target_of(msg)}")
                continue
            link.send_as(msg, msg.get_srcSystem(), msg.get_srcComponent())
            self.to_vehicles += 1

    # ------------------------------------------------------------------ results
    def local_addresses(self) -> dict[str, tuple[str, int]]:
        """Each output's own socket address (a udpout's is ephemeral)."""
        return {out.spec: out.sock.getsockname() for out in self._outputs}

    def stats(self) -> dict:
        return {"to_gcs": self.to_gcs, "to_vehicles": self.to_vehicles, "datagrams": self.datagrams,
                "clients": {out.spec: len(out.clients) for out in self._outputs},
                "clients_expired": sum(out.clients.expired for out in self._outputs),
                "queue_dropped": self.queue_dropped, "refused": dict(self.refusals.counts)}

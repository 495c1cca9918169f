"""GcsRelay: a ground station beside the bridge. Every vehicle's messages go to each GCS output,
each under the vehicle's own sysid, and what a GCS sends goes to the vehicle it addresses
(`target_system`; 0 or none: every vehicle), as a MAVLink router does.

Messages pass as their raw bytes, so a vehicle's signed telemetry reaches the GCS signed and a
GCS's signed command reaches the vehicle signed: the keys stay with the ends. A GCS's mode
change reaches the autopilot, whose HEARTBEAT then shows the bridge a hand-over (the seek ends
as `mode_changed`). All of it runs on the links' I/O loop."""

from __future__ import annotations

from typing import Callable, Protocol

from gasswarm.bridge.link.loop_thread import LoopError, LoopThread
from gasswarm.bridge.link.vehicle_link import LinkError
from gasswarm.mavlink.dialect import mavutil

UDP_BATCH = 64  # datagrams read per wake-up at most


class RawLink(Protocol):
    def write_raw(self, buf: bytes) -> None: ...


class GcsRelay:
    def __init__(self, outputs: list[str], io: LoopThread, log: Callable[[str], None] = print) -> None:
        self.outputs, self.io, self.log = list(outputs), io, log
        self._links: dict[int, RawLink] = {}  # sysid -> the link to that vehicle
        self._conns: list = []
        self._fds: list[int] = []
        self.to_gcs = 0  # messages sent to the outputs (each output counts)
        self.to_vehicles = 0
        self.unroutable = 0  # addressed to a sysid this bridge does not fly

    def open(self) -> None:
        """Open every output (udpout: sends there and hears the replies; udpin: waits for a GCS)."""
        for out in self.outputs:
            try:
                conn = mavutil.mavlink_connection(out, source_system=255)
            except OSError as e:  # a udpin port in use, a host that does not resolve
                self.close()
                raise LinkError(f"gcs.outputs {out!r}: cannot open it: {e}") from None
            conn.mav.robust_parsing = True
            self._conns.append(conn)
        self.io.call(self._watch)
        self.log(f"GCS relay: forwarding to {', '.join(self.outputs)}")

    def attach(self, sysid: int, link: RawLink) -> None:
        self._links[sysid] = link

    def from_vehicle(self, buf: bytes) -> None:
        """One message from a vehicle (its link's I/O loop): to every GCS."""
        for conn in self._conns:
            try:
                conn.write(buf)
                self.to_gcs += 1
            except OSError:  # no GCS there yet (udpout to a closed port): the next one tries again
                pass

    def close(self) -> None:
        if self._fds:
            try:
                self.io.call(self._unwatch)
            except LoopError as e:  # the loop is gone already: nothing left to unwatch
                self.log(f"GCS relay: {e}")
        for conn in self._conns:
            conn.close()
        self._conns = []

    def _watch(self) -> None:
        for conn in self._conns:
            fd = conn.port.fileno()
            self._fds.append(fd)
            self.io.add_reader(fd, lambda c=conn: self._on_readable(c))

    def _unwatch(self) -> None:
        for fd in self._fds:
            self.io.remove_reader(fd)
        self._fds = []

    def _on_readable(self, conn) -> None:
        for _ in range(UDP_BATCH):
            try:
                data = conn.recv()
            except OSError:
                return
            if not data:
                return
            for msg in conn.mav.parse_buffer(data) or ():
                if msg.get_type() != "BAD_DATA":
                    self._route(msg)

    def _route(self, msg) -> None:
        target = getattr(msg, "target_system", 0)
        links = list(self._links.values()) if target == 0 else [self._links.get(target)]
        if links == [None]:
            self.unroutable += 1
            return
        buf = msg.get_msgbuf()
        for link in links:
            link.write_raw(buf)
            self.to_vehicles += 1

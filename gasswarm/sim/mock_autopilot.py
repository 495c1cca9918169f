"""MockAutopilot: N simulated vehicles, each a MAVLink 2 peer on its own loopback socket.

Numbering follows SITL: ArduPilot flavour serves TCP 5760 + 10 i (like `sim_vehicle.py -I i`),
PX4 flavour sends UDP to 14540 + i from 14580 + i (like PX4 multi-instance SITL); vehicle i has
sysid i + 1. One thread runs every vehicle: a selector for the sockets, then the dynamics,
stepped on a speed-up clock.
"""

from __future__ import annotations

import selectors
import threading
from dataclasses import dataclass

from gasswarm.bridge.flavours import FLAVOURS
from gasswarm.bridge.local_frame import LocalFrame
from gasswarm.clock import ScaledClock
from gasswarm.sim.mock_transport import TcpServerEndpoint, UdpEndpoint
from gasswarm.sim.mock_vehicle import MockVehicle, MockVehicleParams

DEFAULT_TRANSPORT = {"ardupilot": "tcp", "px4": "udp"}
DEFAULT_BASE_PORT = {"tcp": 5760, "udp": 14540}
PORT_STRIDE = {"tcp": 10, "udp": 1}
PX4_LOCAL_PORT_OFFSET = 40  # PX4 SITL sends from 14580 + i to 14540 + i
# ArduPilot SITL's default home (CMAC, Canberra).
DEFAULT_ORIGIN = LocalFrame(-35.363261, 149.165230, 584.0)


@dataclass
class VehiclePorts:
    sysid: int
    connection: str  # the pymavlink connection string a bridge uses for this vehicle


class MockAutopilot:
    def __init__(self, vehicles: int = 3, flavour: str = "ardupilot", speedup: float = 1.0,
                 transport: str | None = None, base_port: int | None = None,
                 origin: LocalFrame = DEFAULT_ORIGIN, spawn_ne_m: list[tuple[float, float]] | None = None,
                 params: MockVehicleParams | None = None, sysids: list[int] | None = None,
                 host: str = "127.0.0.1") -> None:
        if flavour not in FLAVOURS:
            raise ValueError(f"flavour must be one of {sorted(FLAVOURS)}, got {flavour!r}")
        if vehicles < 1:
            raise ValueError(f"vehicles must be >= 1, got {vehicles}")
        self.flavour = FLAVOURS[flavour]
        self.transport = transport or DEFAULT_TRANSPORT[flavour]
        if self.transport not in PORT_STRIDE:
            raise ValueError(f"transport must be 'tcp' or 'udp', got {self.transport!r}")
        base = DEFAULT_BASE_PORT[self.transport] if base_port is None else base_port
        spawn = list(spawn_ne_m or [(0.0, 5.0 * i) for i in range(vehicles)])
        sysids = list(sysids or range(1, vehicles + 1))
        if len(spawn) != vehicles or len(sysids) != vehicles:
            raise ValueError(f"{len(spawn)} spawn positions and {len(sysids)} sysids given for {vehicles} vehicles")
        self.clock = ScaledClock(speedup)
        self.endpoints = []
        self.vehicles: list[MockVehicle] = []
        try:
            for i in range(vehicles):
                port = base + PORT_STRIDE[self.transport] * i
                if self.transport == "tcp":
                    ep = TcpServerEndpoint(host, port)
                else:
                    ep = UdpEndpoint(host, port + PX4_LOCAL_PORT_OFFSET, port)
                self.endpoints.append(ep)
                home = LocalFrame(*origin.to_geodetic(spawn[i][0], spawn[i][1], 0.0))
                self.vehicles.append(MockVehicle(sysids[i], self.flavour, home, ep.send, params))
        except OSError:
            self.close()
            raise
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def ports(self) -> list[VehiclePorts]:
        return [VehiclePorts(v.sysid, ep.connection_string) for v, ep in zip(self.vehicles, self.endpoints)]

    def run(self) -> None:
        """Serve until stop() is called. Blocking."""
        sel = selectors.DefaultSelector()
        for vehicle, ep in zip(self.vehicles, self.endpoints):
            ep.register(sel, lambda msg, v=vehicle: v.handle(msg, self.clock.now()))
        try:
            while not self._stop.is_set():
                for key, _ in sel.select(timeout=0.002):
                    key.data()
                now = self.clock.now()
                for vehicle in self.vehicles:
                    vehicle.step(now)
        finally:
            sel.close()
            self.close()

    def start(self) -> "MockAutopilot":
        """Serve in a background thread."""
        self._thread = threading.Thread(target=self.run, name="mock-autopilot", daemon=True)
        self._thread.start()
        return self

    def stop_soon(self) -> None:
        """Ask run() to return; safe from a signal handler."""
        self._stop.set()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def close(self) -> None:
        for ep in self.endpoints:
            ep.close()

    def __enter__(self) -> "MockAutopilot":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

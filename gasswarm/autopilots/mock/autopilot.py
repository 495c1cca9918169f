"""MockAutopilot: N simulated vehicles, each a MAVLink 2 peer on its own loopback socket.

Numbering follows SITL: ArduPilot flavour serves TCP 5760 + 10 i (like `sim_vehicle.py -I i`),
PX4 flavour sends UDP to 14540 + i from 14580 + i (like PX4 multi-instance SITL); vehicle i has
sysid i + 1. One thread runs every vehicle: a selector for the sockets, then the dynamics of
all of them at once (mock/fleet.py), stepped on a speed-up clock.
"""

from __future__ import annotations

import math
import selectors
import threading
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from gasswarm.core.clock import ScaledClock
from gasswarm.core.local_frame import LocalFrame
from gasswarm.core.response import RESPONSES
from gasswarm.mavlink.dialect import enable_signing, mavlink
from gasswarm.mavlink.flavours import FLAVOURS
from gasswarm.autopilots.link_faults import FaultyLink
from gasswarm.autopilots.dynamics import FleetDynamics, MultirotorDynamics
from gasswarm.autopilots.mock.fleet import MockFleet
from gasswarm.autopilots.mock.options import MockOptions
from gasswarm.autopilots.mock.transport import InputGuard, TcpServerEndpoint, UdpEndpoint
from gasswarm.autopilots.mock.types import MockVehicleParams
from gasswarm.autopilots.mock.vehicle import MockVehicle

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
    def __init__(self, vehicles: int = 3, options: MockOptions = MockOptions(),
                 origin: LocalFrame = DEFAULT_ORIGIN, spawn_ne_m: list[tuple[float, float]] | None = None,
                 sysids: list[int] | None = None, host: str = "127.0.0.1",
                 signing_keys: dict[int, bytes] | None = None, params: MockVehicleParams | None = None) -> None:
        """`params`: every vehicle parameter, for tests of the vehicle's timings; it replaces the
        vehicle fields of `options` (ekf_ready_s, gcs_failsafe, gcs_timeout_s, response)."""
        if vehicles < 1:
            raise ValueError(f"vehicles must be >= 1, got {vehicles}")
        flavour = options.flavour
        params = params or options.vehicle_params()
        self.flavour = FLAVOURS[flavour]
        self.transport = options.transport or DEFAULT_TRANSPORT[flavour]
        base = DEFAULT_BASE_PORT[self.transport] if options.base_port is None else options.base_port
        spawn = list(spawn_ne_m or [(0.0, 5.0 * i) for i in range(vehicles)])
        sysids = list(sysids or range(1, vehicles + 1))
        if len(spawn) != vehicles or len(sysids) != vehicles:
            raise ValueError(f"{len(spawn)} spawn positions and {len(sysids)} sysids given for {vehicles} vehicles")
        self.clock = ScaledClock(options.speedup)
        self.faults = options.faults
        denied = self.faults.denied_ids()
        self.endpoints = []
        self.vehicles: list[MockVehicle] = []
        self.links: list[FaultyLink | None] = []
        self._offsets_ned_m = np.array([[n, e, 0.0] for n, e in spawn])  # each vehicle's home in the shared frame
        self.min_separation = {"distance_m": math.inf, "sysids": None, "time_s": None}
        response = RESPONSES[flavour if params.response == "sitl" else params.response]
        dynamics = FleetDynamics(response, vehicles)
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(self.faults.seed).spawn(vehicles)]
        try:
            for i in range(vehicles):
                port = base + PORT_STRIDE[self.transport] * i
                key = (signing_keys or {}).get(sysids[i])
                guard = InputGuard(key)
                if self.transport == "tcp":
                    ep = TcpServerEndpoint(host, port, guard)
                else:
                    ep = UdpEndpoint(host, port + PX4_LOCAL_PORT_OFFSET, port, guard)
                self.endpoints.append(ep)
                home = LocalFrame(*origin.to_geodetic(spawn[i][0], spawn[i][1], 0.0))
                link = None
                if self.faults.per_message:
                    link = FaultyLink(self.faults, rngs[i], ep.send, None)
                    send = lambda buf, link=link: link.send(buf, self.clock.now())  # noqa: E731
                else:
                    send = ep.send
                vehicle = MockVehicle(sysids[i], self.flavour, home, send, params,
                                      dynamics=MultirotorDynamics(fleet=dynamics, index=i))
                if key is not None:
                    enable_signing(vehicle.mav, key)
                if link is not None:
                    link.deliver = vehicle.handle
                if self.faults.refuse_pct or denied:
                    vehicle.forced_result = self._refusals(rngs[i], denied)
                if self.faults.ack_loss_pct:  # its own draws: the other faults' losses stay as they were per seed
                    ack_rng = np.random.default_rng([self.faults.seed, i, 1])
                    vehicle.ack_lost = lambda rng=ack_rng: rng.uniform(0, 100) < self.faults.ack_loss_pct
                self.vehicles.append(vehicle)
                self.links.append(link)
        except OSError:
            self.close()
            raise
        self.fleet = MockFleet(dynamics, self.vehicles)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def ports(self) -> list[VehiclePorts]:
        return [VehiclePorts(v.sysid, ep.connection_string) for v, ep in zip(self.vehicles, self.endpoints)]

    def run(self) -> None:
        """Serve until stop() is called. Blocking."""
        sel = selectors.DefaultSelector()
        for vehicle, ep, link in zip(self.vehicles, self.endpoints, self.links):
            receive = vehicle.handle if link is None else link.receive
            ep.register(sel, lambda msg, r=receive: r(msg, self.clock.now()))
        try:
            while not self._stop.is_set():
                for key, _ in sel.select(timeout=0.002):
                    key.data()
                now = self.clock.now()
                if self.faults.per_message:
                    for link in self.links:
                        link.flush(now)
                if self.fleet.due(now):
                    for vehicle, link, ep in zip(self.vehicles, self.links, self.endpoints):
                        self._timed_faults(vehicle, link, ep, now)
                    self.fleet.step(now, after_step=self._watch_separation)
        finally:
            sel.close()
            self.close()

    def _refusals(self, rng: np.random.Generator, denied: set[int]):
        pct = self.faults.refuse_pct

        def forced(command: int) -> int | None:
            if command in denied:
                return mavlink.MAV_RESULT_DENIED
            if pct and rng.uniform(0, 100) < pct:
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            return None
        return forced

    def _timed_faults(self, vehicle: MockVehicle, link: FaultyLink | None, ep, now: float) -> None:
        f = self.faults
        if vehicle.first_armed_s is None or not f.hits(vehicle.sysid):
            return
        since = now - vehicle.first_armed_s
        fired = vehicle.stats.failsafes
        if f.reboot_at_s is not None and since >= f.reboot_at_s and not vehicle.stats.reboots:
            vehicle.reboot(now, f.reboot_s)
            if isinstance(ep, TcpServerEndpoint):  # SITL's TCP port closes with the process
                ep.drop_clients()
        if f.gps_loss_at_s is not None and since >= f.gps_loss_at_s and vehicle.gps_lost_from_s is None:
            vehicle.lose_gps(now, f.gps_loss_s)
            fired.append(f"GPS lost at {now:.1f} s for {f.gps_loss_s:g} s")
        if (link is not None and f.link_drop_at_s is not None and since >= f.link_drop_at_s
                and link.down_until_s < 0):
            link.down_until_s = now + f.link_drop_s
            fired.append(f"link down at {now:.1f} s for {f.link_drop_s:g} s")

    def _watch_separation(self, now: float) -> None:
        """Ground truth for the safety layer: the closest two vehicles ever came, horizontally,
        in the air or on the ground (one landing on another is the worst case there is), at
        every physics step (20 ms: at 6 m/s closing that misses at most 12 cm of the closest
        approach), from a KD-tree (all pairs were 31,000 distances a step at 250 vehicles)."""
        if len(self.vehicles) < 2:
            return
        p = self.fleet.positions_ne_m(self._offsets_ned_m)
        rows = np.flatnonzero(np.all(np.isfinite(p), axis=1))  # a NaN setpoint's vehicle is nowhere
        if len(rows) < 2:
            return
        p = p[rows]
        dist, nearest = cKDTree(p).query(p, k=2)
        i = int(np.argmin(dist[:, 1]))
        # two at one spot: the tree may name the row itself first
        j, d = int(nearest[i, 1] if nearest[i, 1] != i else nearest[i, 0]), float(dist[i, 1])
        i, j = int(rows[i]), int(rows[j])
        if d < self.min_separation["distance_m"]:
            self.min_separation = {"distance_m": round(d, 3), "time_s": round(now, 2),
                                   "sysids": sorted([self.vehicles[i].sysid, self.vehicles[j].sysid])}

    def stats(self) -> dict:
        """What the mock saw, for fault campaigns and benchmarks (JSON-ready)."""
        out = []
        for v, link, ep in zip(self.vehicles, self.links, self.endpoints):
            s = asdict(v.stats)
            s["input"] = ep.guard.stats()
            s["commands"] = {str(k): n for k, n in s["commands"].items()}
            s["max_setpoint_gap_s"] = round(s["max_setpoint_gap_s"], 3)
            out.append({"sysid": v.sysid, **s, "link": None if link is None else dict(link.stats)})
        sep = dict(self.min_separation)
        if not math.isfinite(sep["distance_m"]):
            sep["distance_m"] = None
        return {"time_s": round(self.clock.now(), 2), "vehicles": out, "min_separation": sep,
                "late_physics_steps": self.fleet.late_steps}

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

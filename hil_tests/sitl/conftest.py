"""Real autopilots in the suite: ArduCopter SITL and PX4 SIH, found by environment variable
(ARDUPILOT_SITL, PX4_SITL) or in the workplace's shared/sitl beside the checkout, and passed
into the configs; without a binary each test is skipped with the reason.

Speed-ups: ArduCopter runs at 5x (its EKF and timeouts in sim time). PX4 SIH flies at 1x:
PX4's rcS stretches its loss timeouts by the speed factor, and at 3x the bridge's wall-clock
jitter (x3 in sim time) made one vehicle in three overfly the source."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from gasswarm.core.local_frame import LocalFrame
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.settings import LinkSettings
from gasswarm.core.clock import ScaledClock
from gasswarm.autopilots.sitl import ENV_BINARY, SitlSwarm, plan_instances

ROOT = Path(__file__).resolve().parents[2]
SHARED = {"ardupilot": ROOT.parent / "shared" / "sitl" / "ardupilot" / "arducopter",
          "px4": ROOT.parent / "shared" / "sitl" / "px4" / "bin" / "px4"}
SPEEDUP = {"ardupilot": 5.0, "px4": 1.0}
DEMO_STARTS = [(-6.0, 35.0), (0.0, 40.0), (6.0, 30.0)]


def sitl_binary(flavour: str) -> Path:
    given = os.environ.get(ENV_BINARY[flavour])
    path = Path(given) if given else SHARED[flavour]
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.skip(f"no {flavour} SITL binary: set {ENV_BINARY[flavour]} (looked for {path})")
    return path


def sitl_config(flavour: str, tmp_path: Path, **overrides) -> dict:
    """configs/sitl_<flavour>.yaml with the binary found here, this suite's speed-up and the
    run directory in tmp_path; `overrides` replace top-level sections' keys."""
    data = yaml.safe_load((ROOT / "configs" / f"sitl_{flavour}.yaml").read_text())
    data["autopilot"].update(binary=str(sitl_binary(flavour)), speedup=SPEEDUP[flavour])
    data["output"]["dir"] = str(tmp_path)
    for section, values in overrides.items():
        if isinstance(values, dict):
            data.setdefault(section, {}).update(values)
        else:
            data[section] = values
    return data


def external(data: dict, swarm: SitlSwarm) -> dict:
    """The same scenario flown on instances the test started itself (autopilot kind external)."""
    data = dict(data)
    data["autopilot"] = {"kind": "external", "speedup": swarm.speedup}
    data["vehicles"] = [{"name": i.name, "sysid": i.sysid, "connection": i.connection, "start_ne_m": list(s)}
                        for i, s in zip(swarm.instances, [v["start_ne_m"] for v in data["vehicles"]])]
    return data


@pytest.fixture
def sitl_factory(tmp_path):
    """Start SITL instances (stopped at the end): sitl_factory(flavour, starts_ne_m, origin)."""
    started = []

    def make(flavour: str, starts=DEMO_STARTS[:1], origin: dict | None = None, names=None,
             speedup: float | None = None) -> SitlSwarm:
        frame = _frame(flavour, origin)
        names = names or [f"v{k}" for k in range(len(starts))]
        plan = plan_instances(flavour, names, list(range(1, len(starts) + 1)),
                              [frame.to_geodetic(*s) for s in starts])
        defaults = SHARED["ardupilot"].parent / "copter.parm"
        swarm = SitlSwarm(flavour, sitl_binary(flavour), plan, speedup or SPEEDUP[flavour], tmp_path / "sitl",
                          defaults=defaults if flavour == "ardupilot" and defaults.is_file() else None)
        started.append(swarm)
        swarm.start()
        return swarm

    yield make
    for s in started:
        s.stop()


def _frame(flavour: str, origin: dict | None) -> LocalFrame:
    o = origin or yaml.safe_load((ROOT / "configs" / f"sitl_{flavour}.yaml").read_text())["origin"]
    return LocalFrame(o["lat_deg"], o["lon_deg"], o["alt_amsl_m"])


def observer(flavour: str, swarm: SitlSwarm, k: int = 0, log=None) -> MavlinkVehicle:
    """A second MAVLink client on instance k (a GCS's port: ArduPilot SERIAL1 TCP 5762 + 10 i,
    PX4's GCS link UDP 18570 + i), with its streams requested."""
    inst = swarm.instances[k]
    conn = (f"tcp:127.0.0.1:{5762 + 10 * inst.instance}" if flavour == "ardupilot"
            else f"udpout:127.0.0.1:{18570 + inst.instance}")
    link = MavlinkVehicle(f"gcs-{inst.name}", conn, inst.sysid, _frame(flavour, None), ScaledClock(swarm.speedup),
                          LinkSettings(gcs_sysid=254), log=log or (lambda m: None))
    link.connect()
    link.request_streams()
    return link


def heading_span_rad(yaws) -> float:
    """How far the heading moved over a flight (rad), wrap-safe."""
    y = np.unwrap(np.asarray(yaws, dtype=float))
    return float(y.max() - y.min())


class PassiveMonitor:
    """Listens to a vehicle's MAVLink without sending anything (no heartbeat: an autopilot's
    datalink-loss failsafe must see no GCS). Keeps the latest mode, armed state and speed."""

    def __init__(self, connection: str, sysid: int, flavour_name: str) -> None:
        import threading

        from gasswarm.mavlink.flavours import FLAVOURS
        from gasswarm.mavlink.dialect import mavlink, mavutil

        self._m = mavlink
        self.flavour = FLAVOURS[flavour_name]
        self.conn = mavutil.mavlink_connection(connection, source_system=253)
        self.sysid = sysid
        self.mode, self.armed, self.speed_h_mps, self.alt_rel_m = "?", None, None, None
        self.modes_seen: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None or msg.get_srcSystem() != self.sysid:
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.type != self._m.MAV_TYPE_GCS:
                self.mode = self.flavour.mode_name(msg.custom_mode)
                self.armed = bool(msg.base_mode & self._m.MAV_MODE_FLAG_SAFETY_ARMED)
                if not self.modes_seen or self.modes_seen[-1] != self.mode:
                    self.modes_seen.append(self.mode)
            elif kind == "GLOBAL_POSITION_INT":
                self.speed_h_mps = math.hypot(msg.vx, msg.vy) / 100.0
                self.alt_rel_m = msg.relative_alt / 1000.0

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.conn.close()


def wait_for(predicate, timeout_wall_s: float, what: str, poll_s: float = 0.05) -> None:
    import time

    deadline = time.monotonic() + timeout_wall_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout_wall_s:g} s (wall)")
        time.sleep(poll_s)

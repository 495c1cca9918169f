"""CAN sensor arrays over real python-can buses: virtual (in process) and udp_multicast (between
processes), replay through python-can's own player, and flights on the mock autopilot."""

import json
import random
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import numpy as np
import pytest
import yaml

from gasswarm.sensors.can_array import CanSensorArray
from gasswarm.can.sensor_spec import CanSensorSpec
from gasswarm.can.protocol import GasArrayProtocol
from gasswarm.bridge.outputs.flight_log import read_log
from gasswarm.bridge.runner import SwarmRunner
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.core.clock import ScaledClock
from gasswarm.config import load_scenario
from gasswarm.controllers.vector_sum import VectorSumController
from gasswarm.emulators.can_board import EmulatedGasBoard
from gasswarm.fields.plumes import GaussianPlume, PlumeModel
from hil_tests.conftest import free_base_port

ROOT = Path(__file__).resolve().parents[1]
RING = [(0.25 * np.cos(a), 0.25 * np.sin(a)) for a in np.arange(6) * np.pi / 3]
SPECS = [CanSensorSpec(i, p, gain=0.01) for i, p in enumerate(RING)]


def udp_bus_kwargs():
    """A multicast group and port of this test's own, so parallel runs do not hear each other."""
    return {"interface": "udp_multicast", "channel": f"239.74.{random.randrange(1, 250)}.{random.randrange(1, 250)}",
            "port": random.randrange(40000, 50000)}


def pose_at(n, e, yaw=0.0):
    return lambda: VehicleState(0.0, np.array([n, e, -5.0]), np.zeros(3), 5.0, yaw, True, "GUIDED")


def test_virtual_bus_array_reads_the_board():
    clock = ScaledClock(1.0)
    plume = GaussianPlume()
    channel = f"gs-{random.random()}"
    board_bus = can.Bus(interface="virtual", channel=channel)
    array = CanSensorArray({"interface": "virtual", "channel": channel}, GasArrayProtocol(node_id=1), SPECS, clock)
    board = EmulatedGasBoard(board_bus, GasArrayProtocol(node_id=1), SPECS, plume, pose_at(2.0, 20.0, 0.3), clock,
                             rate_hz=50).start()
    try:
        assert array.wait_new_frame(2.0)
        time.sleep(0.1)
        state = pose_at(2.0, 20.0, 0.3)()
        frame = array.read(state, clock.now())
        expected = plume.concentration(SensorGeometry(RING).positions_ned_m(state.pos_ne_m, 0.3), 5.0)
        assert frame.valid.all()
        np.testing.assert_allclose(frame.values, expected, atol=0.006)  # 0.01 per count
        assert frame.age_s.max() < 0.1
        # the rate is smoothed over the last ~10 frames: a burst after a scheduling hiccup (67-68 Hz
        # once in a loaded CI run) is in it; the board's 50 Hz, not a precise figure, is what is checked
        assert array.last_snapshot.rate_hz == pytest.approx(np.full(6, 50.0), rel=0.5)
        assert array.counters["unknown_id"] == 0 and array.counters["status_frames"] >= 1
    finally:
        board.stop()
        array.close()
        board_bus.shutdown()


SENDER = """
import sys, time, numpy as np, can
from gasswarm.can.protocol import GasArrayProtocol, Measurement
kw = dict(interface="udp_multicast", channel=sys.argv[1], port=int(sys.argv[2]))
bus, proto = can.Bus(**kw), GasArrayProtocol(node_id=4)
time.sleep(0.5)
for seq in range(1, 101):
    for i in range(6):
        bus.send(proto.encode_measurement(Measurement(i, 1000 + 100 * i, seq, False, False, False, False)))
    bus.send(can.Message(arbitration_id=0x123, data=b"x", is_extended_id=False))  # not ours
    time.sleep(0.01)
bus.shutdown()
"""


def test_udp_multicast_between_two_processes():
    kw = udp_bus_kwargs()
    array = CanSensorArray(kw, GasArrayProtocol(node_id=4), SPECS, ScaledClock(1.0), stale_s=5.0, board_timeout_s=None)
    try:
        proc = subprocess.run([sys.executable, "-c", SENDER, kw["channel"], str(kw["port"])], timeout=30)
        assert proc.returncode == 0
        time.sleep(0.2)
        frame = array.read(pose_at(0, 0)(), 0.0)
        assert frame.valid.all() and frame.raw.tolist() == [1000 + 100 * i for i in range(6)]
        c = array.counters
        assert c["measurements"] == 600 and c["unknown_id"] == 100 and c["sequence_gap"] == 0
    finally:
        array.close()


def headings_by_sequence(array, clock, seconds, done=None):
    """Vector-sum headings of every complete frame, keyed by the sensors' sequence counters."""
    ctl = VectorSumController(SensorGeometry(RING))
    state = pose_at(0, 0)()
    out = {}
    end = time.monotonic() + seconds
    while time.monotonic() < end and not (done is not None and done.is_set()):
        if array.wait_new_frame(0.5):
            frame = array.read(state, clock.now())
            seqs = array.last_snapshot.sequences
            if frame.valid.all() and len(set(seqs)) == 1:  # one whole board cycle, nothing newer yet
                out[seqs] = ctl.decide(frame, state).vel_ne_mps
    return out


def test_replay_through_can_player_gives_the_live_headings(tmp_path):
    clock = ScaledClock(1.0)
    done = threading.Event()
    record = tmp_path / "bench.asc"
    live_kw, replay_kw = udp_bus_kwargs(), udp_bus_kwargs()
    positions = iter(np.linspace([3.0, 30.0], [-1.0, 10.0], 10_000))  # a vehicle moving through the plume
    board_bus = can.Bus(**live_kw)
    array = CanSensorArray(live_kw, GasArrayProtocol(node_id=1), SPECS, clock, recorder=can.Logger(str(record)))
    board = EmulatedGasBoard(board_bus, GasArrayProtocol(node_id=1), SPECS, GaussianPlume(),
                             lambda: pose_at(*next(positions))(), clock, rate_hz=20)
    board.start()
    try:
        live = headings_by_sequence(array, clock, 2.5)
    finally:
        board.stop()
        array.close()  # also closes the recording
        board_bus.shutdown()
    assert len(live) >= 30
    replayed = CanSensorArray(replay_kw, GasArrayProtocol(node_id=1), SPECS, clock)
    again = {}
    try:
        collector = threading.Thread(target=lambda: again.update(headings_by_sequence(replayed, clock, 12.0, done)))
        collector.start()
        subprocess.run([sys.executable, "-m", "can.player", "-i", "udp_multicast", "-c", replay_kw["channel"],
                        f"--bus-kwargs=port={replay_kw['port']}", str(record)], stdout=subprocess.DEVNULL, timeout=30)
        time.sleep(0.3)
        done.set()
        collector.join()
    finally:
        replayed.close()
    common = set(live) & set(again)
    assert len(common) >= 0.8 * len(live)
    for key in common:
        np.testing.assert_allclose(again[key], live[key], atol=1e-9)


def start_mock(speedup: float, base: int, spawn=("-6,35",)):
    cmd = [sys.executable, "-m", "gasswarm", "mock-autopilot", "--vehicles", str(len(spawn)), "--flavour", "ardupilot",
           "--speedup", str(speedup), "--base-port", str(base), "--ekf-ready-s", "2",
           "--origin=-35.363261,149.165230,584.0", *[f"--spawn={s}" for s in spawn]]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("READY")
    return proc


def test_can_flight_reaches_the_source_and_holds_through_a_sensor_dropout(tmp_path):
    """plume -> emulated board (gasswarm can-sim) -> udp_multicast CAN -> bridge -> MAVLink -> mock.

    Four of six sensors go silent mid-flight: the vehicle holds (vector-sum needs 3), says why,
    and flies on to the source when they return."""
    base = free_base_port(1, "tcp")
    data = yaml.safe_load((ROOT / "configs" / "can_demo.yaml").read_text())
    kw = udp_bus_kwargs()
    data["sensors"]["bus"] = {"interface": "udp_multicast", "channel": kw["channel"], "options": {"port": kw["port"]}}
    data["sensors"]["rate_hz"] = 25.0
    data["autopilot"]["speedup"] = 4.0
    data["vehicles"] = [{"name": "alpha", "sysid": 1, "connection": f"tcp:127.0.0.1:{base}", "can_node_id": 1}]
    data["output"]["dir"] = str(tmp_path)
    path = tmp_path / "can.yaml"
    path.write_text(yaml.safe_dump(data))
    mock = start_mock(4.0, base)
    sim = None
    try:
        sim = subprocess.Popen([sys.executable, "-m", "gasswarm", "can-sim", str(path), "--drop", "0,1,2,3",
                                "--drop-at", "14", "--drop-for", "4"], stdout=subprocess.PIPE, text=True)
        assert sim.stdout.readline().startswith("READY")
        messages = []
        summary = SwarmRunner(load_scenario(path), live=False, log=messages.append).run()
    finally:
        for p in (sim, mock):
            if p is not None:
                p.terminate()
                p.wait(timeout=10)
    (v,) = summary["vehicles"]
    assert v["error"] is None and v["outcome"] == "source_found" and v["final_distance_m"] < 1.5, (v, messages)
    rows = read_log(Path(summary["flight_log"]))
    held = [r for r in rows if r["hold"] and "valid sensors" in r["reason"]]
    assert held, ("the dropout did not put the vehicle on hold", messages, v)
    assert sum(held[0]["valid"]) == 2
    after = [r for r in rows if r["t_s"] > held[-1]["t_s"]]
    assert after and not after[0]["hold"] and any(abs(r["cmd_ve_mps"]) > 1.0 for r in after)
    assert any("holding: 2 valid sensors" in m for m in messages) and any("resuming" in m for m in messages)
    assert any("sensor 0 invalid: stale" in m for m in messages)
    assert v["sensor_counters"]["stale"] >= 4


@pytest.mark.parametrize("suffix", [".asc", ".blf", ".log"])
def test_can_bench_shows_the_array_and_records_the_bus(tmp_path, suffix):
    kw = udp_bus_kwargs()
    data = yaml.safe_load((ROOT / "configs" / "can_demo.yaml").read_text())
    data["sensors"]["bus"] = {"interface": "udp_multicast", "channel": kw["channel"], "options": {"port": kw["port"]}}
    path = tmp_path / "bench.yaml"
    path.write_text(yaml.safe_dump(data))
    clock = ScaledClock(1.0)
    board_bus = can.Bus(**kw)
    board = EmulatedGasBoard(board_bus, GasArrayProtocol(node_id=1), SPECS, GaussianPlume(), pose_at(0.0, 12.0),
                             clock, rate_hz=50).start()
    record = tmp_path / f"bus{suffix}"
    try:
        out = subprocess.run([sys.executable, "-m", "gasswarm", "can-bench", str(path), "--duration", "2.5", "--json",
                              "--record", str(record)], capture_output=True, text=True, timeout=60)
    finally:
        board.stop()
        board_bus.shutdown()
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["headings"] > 30 and all(s["valid"] for s in result["sensors"])
    # up to 50 % high: smoothed over ~10 frames, a burst after a scheduling hiccup reads high (67
    # Hz seen); low only by lost frames, which the bound keeps within 20 %
    assert all(40 < s["rate_hz"] < 75 for s in result["sensors"])
    assert result["heading"].split()[0] == "←"  # on the plume axis, 12 m downwind: due west
    frames = list(can.LogReader(str(record)))
    assert len(frames) >= 6 * 50 and {f.arbitration_id for f in frames} == {0x301, 0x701}
    assert result["counters"]["frames"] >= len(frames) - 10


class LinearField(PlumeModel):
    """A field rising at `slope` per metre towards `bearing_deg`, below the config's source
    threshold."""

    source_ne_m = np.zeros(2)

    def __init__(self, bearing_deg: float, slope: float = 200.0, level: float = 100.0) -> None:
        self.d = np.array([np.cos(np.radians(bearing_deg)), np.sin(np.radians(bearing_deg))])
        self.slope, self.level = slope, level

    def concentration(self, points, height_m=0.0):
        return self.level + self.slope * (np.asarray(points) @ self.d)


@pytest.mark.parametrize("faulty", [(3,), (0, 3), (1, 2, 4)])
def test_can_bench_heading_stays_true_with_sensors_flagged_faulty(tmp_path, faulty):
    """A 6-sensor ring in a field rising towards 60 deg, sensors flagged faulty on the bus: the
    bench leaves them out and the heading stays within 2 deg (with sensor 3 out it was 70.9)."""
    kw = udp_bus_kwargs()
    data = yaml.safe_load((ROOT / "configs" / "can_demo.yaml").read_text())
    data["sensors"]["bus"] = {"interface": "udp_multicast", "channel": kw["channel"], "options": {"port": kw["port"]}}
    path = tmp_path / "bench.yaml"
    path.write_text(yaml.safe_dump(data))
    board_bus = can.Bus(**kw)
    board = EmulatedGasBoard(board_bus, GasArrayProtocol(node_id=1), SPECS, LinearField(60.0), pose_at(0.0, 0.0),
                             ScaledClock(1.0), rate_hz=50, faulty=frozenset(faulty)).start()
    try:
        out = subprocess.run([sys.executable, "-m", "gasswarm", "can-bench", str(path), "--duration", "2.0", "--json"],
                             capture_output=True, text=True, timeout=60)
    finally:
        board.stop()
        board_bus.shutdown()
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert [s["index"] for s in result["sensors"] if not s["valid"]] == sorted(faulty)
    bearing = float(result["heading"].split()[1].rstrip("°"))
    assert abs(bearing - 60.0) <= 2.0, result["heading"]

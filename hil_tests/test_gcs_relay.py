"""A ground station beside the bridge: MAVProxy (a GCS written by others) sees every vehicle of
the swarm while the bridge flies it, and a mode change it sends is that vehicle's hand-over."""

import subprocess
import sys
import threading
import time

import pytest

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.bridge.mission import AT_SOURCE
from gasswarm.config import parse_scenario
from hil_tests.helpers import MAVPROXY, WAIT_S, demo_config, free_udp_port, Mavproxy


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (a dev dependency: pip install -e .[dev])")
def test_mavproxy_sees_the_swarm_and_its_mode_change_hands_that_vehicle_over(tmp_path):
    port = free_udp_port()
    proxy = Mavproxy(port, tmp_path)
    data = demo_config("ardupilot", tmp_path)
    data["gcs"] = {"outputs": [f"udpout:127.0.0.1:{port}"]}
    runner, thread, out = fly_in_thread(data)
    try:
        wait_detected_and_seeking(proxy, runner, thread)
        proxy.send("vehicle 2")
        proxy.send("mode LOITER")
        thread.join(timeout=120)
        assert not thread.is_alive()
    finally:
        runner.abort.set()
        thread.join(timeout=30)
        proxy.close()
    by_name = {v["vehicle"]: v for v in out["summary"]["vehicles"]}
    assert by_name["bravo"]["outcome"] == "mode_changed" and by_name["bravo"]["error"] is None
    assert by_name["bravo"]["handed_over"] == "LOITER" and by_name["alpha"]["handed_over"] is None
    assert all(by_name[n]["outcome"] in AT_SOURCE for n in ("alpha", "charlie")), by_name
    assert runner.gcs.to_vehicles >= 1 and runner.gcs.to_gcs > 100


def fly_in_thread(data: dict) -> tuple[SwarmRunner, threading.Thread, dict]:
    runner = SwarmRunner(parse_scenario(data), live=False, log=lambda m: None)
    out: dict = {}
    thread = threading.Thread(target=lambda: out.update(summary=runner.run()), daemon=True)
    thread.start()
    return runner, thread, out


def wait_detected_and_seeking(proxy: Mavproxy, runner: SwarmRunner, thread: threading.Thread) -> None:
    """Until MAVProxy has detected all three vehicles and bravo seeks."""
    for sysid in (1, 2, 3):  # each vehicle under its own sysid, through the one output
        proxy.wait_for(f"Detected vehicle {sysid}:1")
    deadline = time.monotonic() + WAIT_S
    while not (len(runner.runs) == 3 and runner.runs[1].phase == "seeking"):
        assert time.monotonic() < deadline and thread.is_alive(), "bravo never began its seek"
        time.sleep(0.05)


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (a dev dependency: pip install -e .[dev])")
def test_a_signed_mavproxy_takes_a_vehicle_of_a_signed_swarm_and_unsigned_it_cannot(tmp_path):
    """Signed auth end to end: each vehicle signed with its own key, MAVProxy with the GCS key.
    Its unsigned mode change is refused; once it signs, bravo's mode change reaches bravo's
    autopilot (re-signed with bravo's key: the mock rejects anything else), and MAVProxy, which
    now checks signatures, still hears the telemetry (re-signed with the GCS key)."""
    port = free_udp_port()
    proxy = Mavproxy(port, tmp_path, modules="link,mode,cmdlong,signing")
    data = demo_config("ardupilot", tmp_path)
    for v in data["vehicles"]:
        v["signing"] = {"passphrase": f"the key of {v['name']}"}
    data["gcs"] = {"outputs": [f"udpout:127.0.0.1:{port}"], "signing": {"passphrase": "groundstation"}}
    runner, thread, out = fly_in_thread(data)
    try:
        wait_detected_and_seeking(proxy, runner, thread)
        proxy.send("vehicle 1")
        proxy.send("mode LOITER")  # unsigned: refused
        deadline = time.monotonic() + WAIT_S
        while runner.gcs.stats()["refused"].get("unsigned", 0) == 0:
            assert time.monotonic() < deadline, runner.gcs.stats()
            time.sleep(0.05)
        proxy.send("signing key groundstation")
        proxy.wait_for("Setup signing key")
        proxy.send("vehicle 2")
        proxy.send("mode LOITER")
        proxy.wait_for("LOITER")  # bravo's heartbeat in LOITER, accepted by a MAVProxy that checks signatures
        thread.join(timeout=120)
        assert not thread.is_alive()
    finally:
        runner.abort.set()
        thread.join(timeout=30)
        proxy.close()
    by_name = {v["vehicle"]: v for v in out["summary"]["vehicles"]}
    assert by_name["bravo"]["outcome"] == "mode_changed" and by_name["bravo"]["error"] is None
    assert by_name["alpha"]["outcome"] != "mode_changed"
    gcs = out["summary"]["gcs"]
    assert gcs["to_vehicles"] >= 1 and gcs["refused"]["unsigned"] >= 1 and gcs["to_gcs"] > 100


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (a dev dependency: pip install -e .[dev])")
def test_a_replayed_run_shows_mavproxy_every_vehicle(tmp_path):
    """`gasswarm replay` into a GCS: three vehicles' logs (and the bridge's own messages, left
    out) played to MAVProxy, which detects each vehicle."""
    from gasswarm.mavlink.tlog import TlogWriter
    from tests.mavlink.helpers import FakeWall, encoder, heartbeat, position

    run = tmp_path / "run"
    for sysid in (1, 2, 3):
        wall = FakeWall()
        w = TlogWriter(run / f"v{sysid}.tlog", wall_clock=wall)
        vehicle, bridge = encoder(sysid), encoder(255)
        for k in range(30):  # 3 s of a 10 Hz position and a 1 Hz heartbeat
            wall.t += 0.1
            if k % 10 == 0:
                w.write(heartbeat(vehicle))
                w.write(heartbeat(bridge))
            w.write(position(vehicle, 100 * k))
        w.close()
    port = free_udp_port()
    proxy = Mavproxy(port, tmp_path)
    try:
        proxy.wait_for("Telemetry log")  # printed once its UDP socket is bound: nothing sent is lost
        out = subprocess.run([sys.executable, "-m", "gasswarm", "replay", str(run), "--to",
                              f"udpout:127.0.0.1:{port}", "--speed", "3"], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        for sysid in (1, 2, 3):
            proxy.wait_for(f"Detected vehicle {sysid}:1")
        assert not any("Detected vehicle 255" in line for line in proxy.seen)
    finally:
        proxy.close()

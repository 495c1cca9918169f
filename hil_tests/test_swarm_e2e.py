"""End to end: the runner starts the mock autopilot (its own process), flies 3 vehicles over
loopback MAVLink with speed-up, and every vehicle ends near the source."""

import json
import shutil
import signal
import time
import subprocess
import sys
from pathlib import Path

from matplotlib.image import imread
import numpy as np
import pytest
import yaml

from gasswarm.bridge.outputs.flight_log import read_log
from gasswarm.bridge.runner import SwarmRunner
from gasswarm.bridge.mission import AT_SOURCE
from gasswarm.bridge.swarm_picture import HELD_OFF_MARGIN_M
from gasswarm.config import parse_scenario
from gasswarm.mavlink.flavours import FLAVOURS
from gasswarm.experiments.run_report import write_report
from hil_tests.conftest import free_base_port
from hil_tests.helpers import demo_config, render_in_chromium


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_three_vehicles_reach_the_source(tmp_path, flavour):
    cfg = parse_scenario(demo_config(flavour, tmp_path))
    summary = SwarmRunner(cfg, live=False, log=lambda m: None).run()
    keep = cfg.safety.min_separation_m + cfg.safety.separation_buffer_m
    for v in summary["vehicles"]:
        assert v["error"] is None, v
        # the first there finds it; the others stop at the stand-off of the one that holds the
        # spot (before: all three landed within 0.11 m of one another at the source)
        assert v["outcome"] in AT_SOURCE, v
        # (a queue: each within HELD_OFF_MARGIN_M of the separation kept from the one ahead)
        assert v["final_distance_m"] < (1.5 if v["outcome"] == "source_found" else
                                        1.5 + 2 * (keep + HELD_OFF_MARGIN_M)), v
        assert v["path_length_m"] > 20.0
        assert v["landed"]
        # a held-off vehicle names the one it queued behind, another of the swarm
        names = {w["vehicle"] for w in summary["vehicles"]} - {v["vehicle"]}
        assert (v["held_off_by"] in names) if v["outcome"] == "held_off" else v["held_off_by"] is None, v
    assert sum(v["outcome"] == "source_found" for v in summary["vehicles"]) >= 1
    # no vehicle ends on another: the mock's ground truth, every pair, ground included
    assert summary["autopilot"]["min_separation"]["distance_m"] >= cfg.safety.min_separation_m
    assert summary["final_separation_m"]["distance_m"] >= cfg.safety.min_separation_m
    rows = read_log(Path(summary["flight_log"]))
    assert len(rows) == summary["log_lines"]
    assert {r["vehicle"] for r in rows} == {"alpha", "bravo", "charlie"}
    # once the source is found the others end their seeks as they reach their stand-off, each
    # queued behind the one ahead: seconds after it (the demo: 7 and 12 s), where their
    # no_progress rule (15 s of no gain, after the approach) took 30-40 s
    ended_s = {name: max(r["t_s"] for r in rows if r["vehicle"] == name) for name in ("alpha", "bravo", "charlie")}
    found_s = min(ended_s[v["vehicle"]] for v in summary["vehicles"] if v["outcome"] == "source_found")
    for v in summary["vehicles"]:
        if v["outcome"] == "held_off":
            assert ended_s[v["vehicle"]] - found_s < 22.0, (ended_s, found_s)
    for name in ("alpha", "bravo", "charlie"):
        mine = [r for r in rows if r["vehicle"] == name]
        t = np.array([r["t_s"] for r in mine])
        # 10 Hz loop: never faster (late ticks do not catch up in a burst). How much slower is a
        # speed: with two busy processes beside `make test` the median was 0.22 s of sim time
        assert np.all(np.diff(t) > 0) and np.median(np.diff(t)) >= 0.08
        assert len(mine[0]["values"]) == 6
    assert Path(summary["plot"]).stat().st_size > 10_000
    assert json.loads((Path(summary["run_dir"]) / "summary.json").read_text()) == summary
    check_tlogs_and_report(summary, cfg)


def check_tlogs_and_report(summary: dict, cfg) -> None:
    """One .tlog per vehicle, both directions in it, read by pymavlink's mavlogdump.py; the
    report's plots from them, its closest approach the mock's own within a few centimetres."""
    tool = shutil.which("mavlogdump.py", path=str(Path(sys.executable).parent))
    assert sorted(summary["tlogs"]) == ["alpha", "bravo", "charlie"]
    for v in cfg.vehicles:
        out = subprocess.run([sys.executable, tool, "--types", "GLOBAL_POSITION_INT,SET_POSITION_TARGET_LOCAL_NED",
                              summary["tlogs"][v.name]], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        lines = out.stdout.splitlines()
        assert sum("GLOBAL_POSITION_INT" in ln for ln in lines) > 100  # what it heard
        assert sum("SET_POSITION_TARGET_LOCAL_NED" in ln for ln in lines) > 100  # what it sent
    report = write_report(Path(summary["run_dir"]))
    page = Path(report["html"]).read_text()
    assert page.count("data:image/png;base64,") == 5
    # the figures read off the logs are a table, a row per vehicle and per pair, not a JSON line
    assert page.count("<td>worst setpoint gap, ") == 3 and page.count("<td>closest approach, ") == 3
    assert '{"worst_setpoint_gap_s"' not in page
    # and a browser shows it: both tables, every plot decoded, the page drawn
    dom, shot = render_in_chromium(Path(report["html"]), Path(summary["run_dir"]) / "browser")
    assert dom.count("<table>") == 2 and dom.count("<img") == 5 and dom.count("<tr>") == 1 + 3 + 1 + 6
    drawn = (imread(shot)[..., :3] < 0.9).any(axis=-1)  # not white (a blank page: 0 and 0)
    # what was seen drawn: 11 % of the pixels, on 78 % of the rows of a 1000 x 4000 window
    assert drawn.mean() > 0.05 and drawn.any(axis=1).mean() > 0.5, (drawn.mean(), drawn.any(axis=1).mean())
    assert all(Path(p).stat().st_size > 10_000 for p in report["pngs"].values())
    assert min(report["closest_approach_m"].values()) == pytest.approx(
        summary["autopilot"]["min_separation"]["distance_m"], abs=0.15)
    # under the autopilot's own setpoint timeout (ArduCopter's GUID_TIMEOUT 3 s, PX4's
    # COM_OF_LOSS_T 1 s): the safety figure; tighter is a speed, the bench's
    timeout_s = FLAVOURS[cfg.autopilot.flavour].setpoint_timeout_s
    assert all(0 < gap < timeout_s for gap in report["worst_setpoint_gap_s"].values()), report["worst_setpoint_gap_s"]


def test_fly_json_from_the_command_line(tmp_path):
    path = tmp_path / "scenario.yaml"
    data = demo_config("ardupilot", tmp_path)
    data["output"]["log_format"] = "csv"
    path.write_text(yaml.safe_dump(data))
    out = subprocess.run([sys.executable, "-m", "gasswarm", "fly", str(path), "--json"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert [v["vehicle"] for v in summary["vehicles"]] == ["alpha", "bravo", "charlie"]
    assert all(v["outcome"] in AT_SOURCE for v in summary["vehicles"])
    assert summary["flight_log"].endswith(".csv") and len(read_log(Path(summary["flight_log"]))) == summary["log_lines"]


def test_unreachable_vehicle_is_reported_not_crashed(tmp_path):
    """An external autopilot that is not there: a named error per vehicle, exit code 1, no traceback."""
    data = demo_config("ardupilot", tmp_path)
    port = free_base_port(1, "udp")
    data["autopilot"] = {"kind": "external", "speedup": 20.0}
    data["vehicles"] = [{"name": "lonely", "sysid": 1, "connection": f"udpin:127.0.0.1:{port}"}]
    path = tmp_path / "nobody.yaml"
    path.write_text(yaml.safe_dump(data))
    out = subprocess.run([sys.executable, "-m", "gasswarm", "fly", str(path), "--json"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 1
    (v,) = json.loads(out.stdout)["vehicles"]
    assert "no HEARTBEAT from sysid 1" in v["error"] and v["outcome"] == "error"
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_lands_every_vehicle_and_keeps_the_log(tmp_path, sig):
    data = demo_config("ardupilot", tmp_path, speedup=5.0)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.Popen([sys.executable, "-m", "gasswarm", "fly", str(path), "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    logs = []
    while time.monotonic() < deadline and not logs:
        logs = [p for p in tmp_path.glob("demo-*/flight_log.jsonl") if len(p.read_text().splitlines()) > 30]
        time.sleep(0.1)
    assert logs, "the flight did not start"
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    summary = json.loads(out)
    for v in summary["vehicles"]:
        assert v["outcome"] == "aborted" and v["landed"] and v["error"] is None, v
    rows = read_log(logs[0])
    assert len(rows) == summary["log_lines"]
    assert "Traceback" not in err


def test_a_mock_that_cannot_bind_is_a_clear_error(tmp_path):
    """The runner fails before it has links or loops: the error that says why must come out."""
    import socket

    from gasswarm.autopilots.mock.process import MockProcessError

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        data = demo_config("ardupilot", tmp_path)
        data["autopilot"]["base_port"] = busy.getsockname()[1]
        with pytest.raises(MockProcessError, match="cannot open its sockets: .*Address already in use"):
            SwarmRunner(parse_scenario(data), live=False, log=lambda m: None).run()


def test_on_source_hover_holds_the_finders_until_every_seek_has_ended(tmp_path):
    data = demo_config("ardupilot", tmp_path)
    data["flight"]["on_source"] = "hover"
    messages = []
    cfg = parse_scenario(data)
    summary = SwarmRunner(cfg, live=False, log=messages.append).run()
    assert all(v["outcome"] in AT_SOURCE and v["landed"] for v in summary["vehicles"]), summary["vehicles"]
    found = [v for v in summary["vehicles"] if v["outcome"] == "source_found"]
    assert found and all(v["source_estimate"]["reading"] >= 230.0 for v in found)
    assert any(m.startswith(f"{found[0]['vehicle']}: SOURCE at N") for m in messages)
    assert summary["autopilot"]["min_separation"]["distance_m"] >= cfg.safety.min_separation_m


def test_on_source_rtl_sends_the_finder_home_and_the_others_keep_clear_of_it(tmp_path):
    data = demo_config("ardupilot", tmp_path)
    data["flight"]["on_source"] = "rtl"
    cfg = parse_scenario(data)
    summary = SwarmRunner(cfg, live=False, log=lambda m: None).run()
    starts = {v.name: np.array(v.start_ne_m) for v in cfg.vehicles}
    found = [v for v in summary["vehicles"] if v["outcome"] == "source_found"]
    assert found, summary["vehicles"]
    for v in summary["vehicles"]:
        assert v["outcome"] in AT_SOURCE and v["landed"] and v["error"] is None, v
        at_home = np.linalg.norm(np.array(v["final_position_ne_m"]) - starts[v["vehicle"]])
        if v["outcome"] == "source_found":  # landed where it took off, 30-40 m from the source
            assert at_home < 1.0 and v["source_estimate"] is not None, v
        else:
            assert at_home > 20.0, v  # the others end at the source
    assert summary["autopilot"]["min_separation"]["distance_m"] >= cfg.safety.min_separation_m


def test_the_source_is_announced_as_a_statustext_on_the_link():
    """What a GCS behind the autopilot (or a router) is shown."""
    from gasswarm.mavlink.dialect import mavutil
    from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
    from gasswarm.core.clock import ScaledClock
    from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN

    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    port = listener.port.getsockname()[1]
    link = MavlinkVehicle("alpha", f"udpout:127.0.0.1:{port}", 1, DEFAULT_ORIGIN, ScaledClock(1.0), log=lambda m: None)
    link._conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        link.announce("alpha source N0.0 E0.6 m lvl 262")
        msg = listener.recv_match(type="STATUSTEXT", blocking=True, timeout=5)
        assert msg is not None and msg.text == "alpha source N0.0 E0.6 m lvl 262"
        assert msg.get_srcSystem() == 255
    finally:
        link._conn.close()
        listener.close()

"""How a run ends when it is stopped from outside: the safe action per config, and a log that
survives even SIGKILL (no handler runs) complete up to its last line."""

import json
import signal
import subprocess
import sys
import time

import yaml

from gasswarm.bridge.outputs.flight_log import read_log
from hil_tests.helpers import demo_config


def start_flight(tmp_path, data):
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.Popen([sys.executable, "-m", "gasswarm", "fly", str(path), "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        logs = [p for p in tmp_path.glob("demo-*/flight_log.jsonl") if len(p.read_text().splitlines()) > 60]
        if logs:
            return proc, logs[0]
        time.sleep(0.1)
    proc.kill()
    raise AssertionError("the flight did not start")


def test_sigterm_with_safe_action_rtl_brings_every_vehicle_home(tmp_path):
    data = demo_config("px4", tmp_path)
    data["safety"]["safe_action"] = "rtl"
    proc, _ = start_flight(tmp_path, data)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    summary = json.loads(out)
    starts = {v["name"]: v["start_ne_m"] for v in data["vehicles"]}
    for v in summary["vehicles"]:
        assert v["outcome"] == "aborted" and v["landed"] and v["error"] is None, v
        home = starts[v["vehicle"]]
        assert abs(v["final_position_ne_m"][0] - home[0]) < 1.0 and abs(v["final_position_ne_m"][1] - home[1]) < 1.0


def test_sigkill_leaves_a_log_complete_to_its_last_line(tmp_path):
    proc, log = start_flight(tmp_path, demo_config("ardupilot", tmp_path))
    time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    # the mock autopilot is the runner's child in its own session: it goes on, as a real
    # autopilot would after its bridge died; stop it here
    found = subprocess.run(["pkill", "-f", f"mock-autopilot.*{data_port(log)}"], check=False).returncode == 0
    assert found, "the mock autopilot the bridge left was not found: it would run on, loading the machine"
    text = log.read_text()
    assert text.endswith("\n")  # every line written is whole: flushed line by line
    rows = read_log(log)
    assert len(rows) > 60 and all(set(r) >= {"t_s", "vehicle", "pos_n_m", "cmd_vn_mps"} for r in rows)


def data_port(log) -> str:
    cfg = json.loads((log.parent / "config.json").read_text())
    return f'"base_port":{cfg["autopilot"]["base_port"]}'  # in the child's --options-json

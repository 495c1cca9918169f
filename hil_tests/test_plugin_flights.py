"""Plugins flown by the bridge on the mock autopilot over real MAVLink sockets: the example
package's controller by its entry point, its serial sensor board on a loopback socket, and
plugins that break the contract: the runner's hold, stall and safe-state handling, with the
plugin named in the log."""

import socket
import threading
import time
from pathlib import Path

from gasswarm.bridge.outputs.flight_log import read_log
from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario
from hil_tests.helpers import demo_config

SAMPLES = "tests.plugin_samples"


def fly(data):
    messages = []
    summary = SwarmRunner(parse_scenario(data), live=False, log=messages.append).run()
    return summary, messages


def one_vehicle(tmp_path, controller, **flight):
    data = demo_config("ardupilot", tmp_path)
    data["vehicles"] = data["vehicles"][:1]
    data["controller"] = controller
    data["flight"].update(flight)
    return data


def test_the_example_plugin_flies_the_demo_by_its_entry_point(tmp_path):
    data = demo_config("ardupilot", tmp_path)
    data["controller"] = {"kind": "moth_cast", "threshold": 2.0, "stopping": data["controller"]["stopping"]}
    summary, messages = fly(data)
    outcomes = [v["outcome"] for v in summary["vehicles"]]
    assert "source_found" in outcomes, (summary["vehicles"], messages[-20:])
    for v in summary["vehicles"]:
        assert v["error"] is None and not v["safety_violations"], v
        assert v["closest_approach_m"] >= 2.0, v
    found = next(v for v in summary["vehicles"] if v["outcome"] == "source_found")
    assert found["final_distance_m"] < 2.0, found
    reasons = {r["reason"].split(" ")[1] for r in read_log(Path(summary["flight_log"])) if r["reason"].startswith("moth")}
    assert {"surge", "cast"} <= reasons, reasons  # both halves of its program flew


def test_a_plugin_that_raises_lands_its_vehicle_and_is_named(tmp_path):
    summary, messages = fly(one_vehicle(tmp_path, {"kind": "plugin", "class": f"{SAMPLES}:Northward",
                                                   "params": {"fail_after": 20, "how": "raise"}}))
    v = summary["vehicles"][0]
    assert v["outcome"] == "error" and v["error"] == (
        f"PluginFault: controller plugin ({SAMPLES}:Northward): decide raised ZeroDivisionError: "
        "the plugin divided by zero"), v
    assert "alpha: commanded to land" in messages and v["path_length_m"] > 0.5, messages


def test_a_plugin_that_returns_nan_holds_its_vehicle_and_is_named(tmp_path):
    summary, messages = fly(one_vehicle(tmp_path, {"kind": "plugin", "class": f"{SAMPLES}:Northward",
                                                   "params": {"fail_after": 20, "how": "nan"}}, max_flight_time_s=8.0))
    v = summary["vehicles"][0]
    assert v["error"] is None and v["outcome"] == "timeout", v
    said = [m for m in messages if m.startswith("alpha: holding: controller plugin")]
    assert said and "returned a non-finite velocity (nan, 0.0): holding" in said[0], messages
    rows = [r for r in read_log(Path(summary["flight_log"])) if r["hold"]]
    # held: the envelope brings the command down at its acceleration limit, then zero to the end
    assert len(rows) > 20 and all(r["cmd_vn_mps"] == 0.0 and r["cmd_ve_mps"] == 0.0 for r in rows[-10:]), rows[-10:]


def test_a_plugin_that_blocks_is_caught_by_the_stall_watchdog_and_named(tmp_path):
    summary, messages = fly(one_vehicle(tmp_path, {"kind": "plugin", "class": f"{SAMPLES}:Northward",
                                                   "params": {"fail_after": 20, "how": "block", "block_s": 8.0}},
                                        control_stall_s=3.0))
    v = summary["vehicles"][0]
    assert v["outcome"] == "error" and "the control loop has not run for" in v["error"], v
    assert f"alpha's controller plugin ({SAMPLES}:Northward) has been in decide for" in v["error"], v
    assert "alpha: commanded to land" in messages


class AsciiBoard:
    """A serial board behind a serial-to-TCP bridge: one line of six readings every 50 ms."""

    def __init__(self, line: bytes) -> None:
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port, self.line, self.stop = self.server.getsockname()[1], line, threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        conn, _ = self.server.accept()
        with conn:
            while not self.stop.is_set():
                try:
                    conn.sendall(self.line)
                except OSError:  # the bridge closed its port at the end of the flight
                    return
                time.sleep(0.05)


def test_the_example_serial_board_feeds_a_flight_over_a_loopback_socket(tmp_path):
    board = AsciiBoard(b"12.0,11.0,10.0,9.0,10.0,11.0\n")  # strongest at the nose: vector-sum flies forward
    try:
        data = one_vehicle(tmp_path, {"kind": "vector_sum", "speed_mps": 1.0}, max_flight_time_s=10.0)
        data["sensors"] = {"kind": "serial_ascii", "url": f"socket://127.0.0.1:{board.port}",
                           "geometry": {"kind": "ring", "count": 6, "radius_m": 0.25}}
        summary, messages = fly(data)
    finally:
        board.stop.set()
    v = summary["vehicles"][0]
    assert v["error"] is None and v["outcome"] == "timeout", (v, messages[-10:])
    rows = read_log(Path(summary["flight_log"]))
    assert rows and all(r["values"] == [12.0, 11.0, 10.0, 9.0, 10.0, 11.0] and all(r["valid"]) for r in rows[5:])
    assert v["path_length_m"] > 3.0, v

"""What the loopback tests share: the demo scenario, free ports, MAVProxy beside the bridge or
as a router, a link to the mock."""

import json
import os
import queue
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.settings import GCS_COMPONENT, per_drone_component
from gasswarm.bridge.mission import AT_SOURCE
from gasswarm.core.clock import ScaledClock
from hil_tests.conftest import free_base_port

ROOT = Path(__file__).resolve().parents[1]
SPEEDUP = 5.0
MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
WAIT_S = 60.0  # wall seconds for what MAVProxy must print: bounded, generous for a busy machine


def link_to(mock, settings=None, index=0, log=None):
    port = mock.ports[index]
    link = MavlinkVehicle(f"v{index}", port.connection, port.sysid, DEFAULT_ORIGIN, ScaledClock(mock.clock.speedup),
                          settings, log=log or (lambda m: None))
    link.connect()
    return link


def router(masters: list[str], outs: list[str], cwd) -> subprocess.Popen:
    """MAVProxy joining the vehicles' links; its own stream-rate requests off (--streamrate=-1),
    so the bridges' SET_MESSAGE_INTERVAL rates stand."""
    argv = [sys.executable, MAVPROXY, "--non-interactive", "--nowait", "--streamrate=-1", "--source-system=250",
            "--default-modules=link", "--state-basedir", str(cwd)]
    argv += [f"--master={m}" for m in masters] + [f"--out={o}" for o in outs]
    return subprocess.Popen(argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


MAVLINK_ROUTERD = Path(os.environ.get("MAVLINK_ROUTERD") or ROOT.parent / "shared" / "mavlink-router" / "mavlink-routerd")


def mavlink_router(drones: list[str], bridge_ports: list[int], cwd: Path, sysids: list[int]) -> subprocess.Popen:
    """mavlink-routerd joining every drone's link and every bridge on one network, as a mesh
    radio does: it forwards a message with no target (positions, readings, heartbeats) to every
    endpoint but its own, and a command to the endpoint its target was heard on. `drones`:
    'tcp:HOST:PORT' (the router connects: ArduCopter SITL serves TCP) or 'udp:HOST:PORT' (it
    listens: PX4 SITL sends there). Each bridge listens on 127.0.0.1:PORT (udpin), the router
    sends to it. Drone k (sysid `sysids[k]`) hears only its own bridge (sysid 255, its
    per_drone_component) and a GCS (255, 190), not the other drones (a PX4 takes in every
    ODOMETRY it hears, and refused the others' at hundreds of STATUSTEXTs a second) nor the
    other bridges (their heartbeats would keep its GCS failsafe quiet after its own bridge
    died). Its own TCP server off (5760 is SITL instance 0's). The .conf and the log are kept
    in `cwd`."""
    lines = ["[General]", "TcpServerPort = 0", "ReportStats = false", ""]
    for k, d in enumerate(drones):
        kind, host, port = d.split(":")
        only_ground = (f"AllowSrcSysOut = 255\nAllowSrcCompOut = {per_drone_component(sysids[k])},"
                       f"{GCS_COMPONENT}")
        if kind == "tcp":
            lines += [f"[TcpEndpoint drone{k}]", f"Address = {host}", f"Port = {port}", "RetryTimeout = 1",
                      only_ground, ""]
        else:
            lines += [f"[UdpEndpoint drone{k}]", "Mode = Server", f"Address = {host}", f"Port = {port}", only_ground,
                      ""]
    for k, p in enumerate(bridge_ports):
        lines += [f"[UdpEndpoint bridge{k}]", "Mode = Normal", "Address = 127.0.0.1", f"Port = {p}", ""]
    conf = Path(cwd) / "mavlink-router.conf"
    conf.write_text("\n".join(lines))
    with open(Path(cwd) / "mavlink-router.log", "w") as log:  # the child keeps its own descriptor
        return subprocess.Popen([str(MAVLINK_ROUTERD), "-c", str(conf)], stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT)


def fly_per_drone(data: dict, masters: list[str] | None, tmp_path, speedup: float,
                  ports: list[int] | None = None) -> list[dict]:
    """Each vehicle of `data` flown by its own `gasswarm fly --vehicle` process, its link the
    router's output for it; the router's masters are the vehicles' own links. The summaries.
    With masters None the caller runs the router, sending to the bridges on `ports`."""
    ports = ports or [free_udp_port() for _ in data["vehicles"]]
    data = dict(data, autopilot={"kind": "external", "speedup": speedup})
    data["vehicles"] = [dict(v, connection=f"udpin:127.0.0.1:{p}") for v, p in zip(data["vehicles"], ports)]
    data["output"] = dict(data["output"], dir=str(tmp_path))
    path = tmp_path / "swarm.yaml"
    path.write_text(yaml.safe_dump(data))
    proxy = router(masters, [f"udpout:127.0.0.1:{p}" for p in ports], tmp_path) if masters is not None else None
    # stderr to a file each: read one bridge at a time, the others' pipes filled and blocked them
    errs = [open(tmp_path / f"bridge-{v['name']}.log", "w+") for v in data["vehicles"]]
    bridges = [subprocess.Popen([sys.executable, "-m", "gasswarm", "fly", str(path), "--vehicle", v["name"], "--json",
                                 "--no-live"], stdout=subprocess.PIPE, stderr=err, text=True)
               for v, err in zip(data["vehicles"], errs)]
    try:
        results = []
        for b, err in zip(bridges, errs):
            out, _ = b.communicate(timeout=300)
            err.seek(0)
            results.append((out, err.read()))
    finally:
        for b in bridges:
            if b.poll() is None:
                b.kill()
        if proxy is not None:
            proxy.terminate()
            proxy.wait(timeout=10)
        for err in errs:
            err.close()
    summaries = []
    for b, (out, err) in zip(bridges, results):
        assert b.returncode == 0, err[-2000:]
        summaries.append(json.loads(out))
    return summaries


def check_flown_apart(summaries: list[dict], cfg, seek_state_heard: bool = True) -> list[dict]:
    """seek_state_heard False: a router that does not forward between the bridges (MAVProxy),
    so none hears another's seek state. A vehicle waiting behind one still flown then has only
    its no_progress rule, and on a loaded run one was pushed sideways out of the plume and ended
    18.9 m out, and a finder circled 1 m from the source without its reading confirming (CI,
    stop 34): there the queue's distances are not asked, and the source reached is."""
    vehicles = [s["vehicles"][0] for s in summaries]
    assert [v["vehicle"] for v in vehicles] == [v.name for v in cfg.vehicles]
    keep = cfg.safety.min_separation_m + cfg.safety.separation_buffer_m
    for v in vehicles:
        assert v["error"] is None, v
        assert v["landed"], v
        # the first there finds it; the others stop short of it, held off by the vehicle ahead
        # (a landed one, "sysid N") or waiting behind one still flown (no_progress)
        assert v["outcome"] in AT_SOURCE or v["outcome"] == "no_progress", v
        if seek_state_heard or v["outcome"] in AT_SOURCE:
            assert v["final_distance_m"] < 1.5 + 3 * keep, v
    if seek_state_heard:
        assert sum(v["outcome"] == "source_found" for v in vehicles) >= 1
    else:
        assert min(v["closest_to_source_m"] for v in vehicles) < 1.5, vehicles
    # each bridge saw the others (their positions came through the router)
    assert all(v["closest_approach_m"] is not None and v["closest_approach_m"] < 15.0 for v in vehicles), vehicles
    return vehicles


def flight_story(summary: dict, messages: list[str], last: int = 40) -> str:
    """What an assertion about a flight prints when it fails: each vehicle's outcome and where it
    ended, and the run's last `messages` (the runner's log): a flight on a real autopilot is not
    flown again the same way, so what CI printed is all there is to go on."""
    keys = ("outcome", "final_distance_m", "closest_to_source_m", "final_position_ne_m", "path_length_m", "time_s",
            "held_off_by", "closest_approach_m", "safety_interventions", "safety_violations", "error")
    rows = [f"{v['vehicle']}: " + ", ".join(f"{k} {v.get(k)}" for k in keys) for v in summary["vehicles"]]
    return "\n".join(["", *rows, f"the last {min(last, len(messages))} of {len(messages)} messages:",
                      *messages[-last:]])


def assert_round_the_walls(summary: dict, cfg, story: str) -> None:
    """A flight of configs/turbulent_walls.yaml (the chicane in the site map), by every position
    each vehicle sent (its .tlog, take-off and landing too): none within wall_clearance_m of a
    wall, no move through one, no safety violation; the vehicles slid along them (the wall-following
    turned one at least) and one got round both (the first stands 12 m east of the source)
    to within 4 m of the source (how close is the search's figure, the bench's to measure:
    whether it declared it is the belief's, which knows no walls; a finder that declares stops
    up to about 1 m short, and a run that timed out had every vehicle within 4.3 m)."""
    from gasswarm.experiments.run_report import tlog_tracks
    from gasswarm.mavlink.tlog import read_tlog

    walls = cfg.site.build()
    msgs = {n: read_tlog(Path(p)) for n, p in summary["tlogs"].items()}
    tracks = tlog_tracks(msgs, {v.name: v.sysid for v in cfg.vehicles}, cfg.origin.build(),
                         getattr(cfg.autopilot, "speedup", 1.0))
    assert set(tracks) == {v.name for v in cfg.vehicles}, story
    for name, (_, ne) in tracks.items():
        closest = min(walls.clearance_m(p) for p in ne)
        assert closest >= cfg.safety.wall_clearance_m, f"{name}: {closest:.2f} m from a wall{story}"
        assert not any(walls.crossed(a, b) for a, b in zip(ne[:-1], ne[1:])), f"{name} crossed a wall{story}"
    for v in summary["vehicles"]:
        assert v["error"] is None and not v["safety_violations"] and v["closest_to_source_m"] is not None, story
    # turned along a wall by the wall-following (one at least: one queued early, or through the
    # opening, may meet none). Not required: that the envelope's walls layer
    # bound one too (a CI run on ArduCopter SITL, whose three were all turned in time, had none:
    # the clearance above, by every position sent, is the proof that matters)
    assert any(v["safety_interventions"].get("wall_follow", 0) > 0 for v in summary["vehicles"]), story
    first = min(summary["vehicles"], key=lambda v: v["closest_to_source_m"])
    assert first["closest_to_source_m"] < 4.0 and first["final_position_ne_m"][1] < 12.0, story


def assert_shared_for_its_seek(v: dict, vehicles: list[dict], sysids: dict[str, int], share_frac: float = 0.8,
                               heard_frac: float = 0.5, least: int = 10) -> None:
    """A turbulent flight's vehicle summary `v`: it shared its reading every SHARE_PERIOD_S of its
    seek (at least share_frac of those), and heard from each of the other `vehicles` (sysids: by
    name) at least heard_frac of what that one could have told it: the 0.5 s periods of its own
    seek, or as many as the other shared, if fewer (`least` at the fewest). A vehicle whose seek
    went on after the others' had ended heard nothing more from them (once, on a loaded mock: 47 s
    on after the find, 121 heard against its seek's 219 periods)."""
    from gasswarm.mavlink.shared_reading import SHARE_PERIOD_S

    periods = v["time_s"] / SHARE_PERIOD_S
    assert v["readings_shared"] >= max(least, share_frac * periods), v
    others = [o for o in vehicles if o["vehicle"] != v["vehicle"]]
    assert set(v["readings_heard"]) == {str(sysids[o["vehicle"]]) for o in others}, v
    for o in others:
        could = min(periods, o["readings_shared"])
        assert v["readings_heard"][str(sysids[o["vehicle"]])] >= max(least, heard_frac * could), (v, o["vehicle"])


def assert_scored_as_the_simulator(summary: dict) -> None:
    """The run's search_score agrees with its vehicles' tracks: a vehicle has an arrival exactly
    when its seek came within the radius of the source (its closest, when it flew no way home),
    reached no later than its seek ended and over no more than it flew; the score is the first
    vehicle there by the run's clock, or None if none came that close."""
    from gasswarm.core.path_metrics import ARRIVAL_RADIUS_M

    came = []
    for v in summary["vehicles"]:
        a = v["arrival"]
        closest = v["closest_to_source_m"]  # rounded to the mm: a closest at the radius itself can go either way
        if v["returned"] is None and closest is not None and abs(closest - ARRIVAL_RADIUS_M) > 1e-3:
            assert (a is not None) == (closest < ARRIVAL_RADIUS_M), v
        if a is not None:
            assert a["time_s"] <= v["time_s"] + 1e-6 and a["path_m"] <= v["path_length_m"] + 1e-3, v
            assert a["path_efficiency"] is None or 0.0 <= a["path_efficiency"] <= 1.0, v  # None: no way round walls
            came.append(v)
    score = summary["search_score"]
    if not came:
        assert score is None, summary["vehicles"]
        return
    first = min(came, key=lambda v: v["arrival"]["run_time_s"])
    assert score == {"vehicle": first["vehicle"], "radius_m": ARRIVAL_RADIUS_M, **first["arrival"]}, score


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Mavproxy:
    """MAVProxy listening for the bridge's GCS output, its console read line by line."""

    def __init__(self, port: int, cwd: Path, modules: str = "link,mode,cmdlong") -> None:
        self.proc = subprocess.Popen(
            [sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--source-system=250",
             "--state-basedir", str(cwd), "--nowait", f"--default-modules={modules}"],
            cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip())

    def wait_for(self, text: str, timeout_s: float = WAIT_S) -> str:
        deadline = time.monotonic() + timeout_s
        for line in self.seen:
            if text in line:
                return line
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                continue
            self.seen.append(line)
            if text in line:
                return line
        raise AssertionError(f"MAVProxy did not print {text!r} within {timeout_s:g} s; it printed:\n"
                             + "\n".join(self.seen[-30:]))

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def turbulent_on_sitl(data: dict, flavour: str, autopilot: dict) -> dict:
    """A turbulent scenario (configs/turbulent_*.yaml, `data`) on SITL, `autopilot` its autopilot
    section. On PX4 SIH, sitl_px4.yaml's safety section but the scenario's fence (its braking,
    response and the 4 m it keeps), its velocity-bias correction (SIH's creep: without it, past
    the chicane's walls one vehicle came 0.66 m from a wall in one run of two, inside the 1 m
    clearance), and the swarm method's stand-off beyond the 4 m, as in the simulator."""
    from gasswarm.config.safety import SafetyConfig
    from gasswarm.controllers.swarm_belief import least_standoff_m

    data = dict(data, autopilot=dict(autopilot))
    if flavour == "px4":
        sitl = yaml.safe_load((ROOT / "configs" / "sitl_px4.yaml").read_text())
        data["safety"] = {**data["safety"], **{k: v for k, v in sitl["safety"].items()
                                               if k not in ("geofence", "safe_action")}}
        data["flight"] = dict(data["flight"], velocity_bias_tau_s=sitl["flight"]["velocity_bias_tau_s"])
        safety = SafetyConfig.model_validate(data["safety"])
        keep = safety.min_separation_m + safety.separation_buffer_m
        data["controller"] = dict(data["controller"], standoff_m=least_standoff_m(keep))
    return data


def demo_config(flavour: str, tmp_path: Path, **autopilot) -> dict:
    data = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    transport = "tcp" if flavour == "ardupilot" else "udp"
    # speed-up 5, not the demo's 10: a scheduling hiccup on a loaded CI machine costs half the overshoot
    data["autopilot"].update(flavour=flavour, base_port=free_base_port(3, transport), speedup=5.0)
    data["autopilot"].update(autopilot)
    data["output"]["dir"] = str(tmp_path)
    return data


CHROMIUM = shutil.which("chromium")
# the flags a root CI machine with no network needs (the machine's notes: background
# networking refused, no sandbox as root)
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")


def render_in_chromium(page: Path, out_dir: Path, width: int = 1000, height: int = 4000) -> tuple[str, Path]:
    """Debian's Chromium, headless, opens `page`: (the DOM it built, a screenshot of it). Skips
    where no Chromium is installed, unless GASSWARM_REQUIRE_BROWSER is set (.ci/run installs it)."""
    import os

    import pytest

    if CHROMIUM is None:
        if os.environ.get("GASSWARM_REQUIRE_BROWSER"):
            pytest.fail("chromium is not installed, and GASSWARM_REQUIRE_BROWSER asks for it")
        pytest.skip("no chromium: apt-get install chromium (.ci/run does)")
    out_dir.mkdir(parents=True, exist_ok=True)
    base = [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={out_dir / 'profile'}", f"--window-size={width},{height}"]
    dom = subprocess.run([*base, "--dump-dom", page.resolve().as_uri()], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    shot = out_dir / "page.png"
    run = subprocess.run([*base, f"--screenshot={shot}", page.resolve().as_uri()], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0 and shot.is_file(), run.stderr[-2000:]
    return dom.stdout, shot

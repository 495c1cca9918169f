"""The fuzz campaign: random and mutated MAVLink from an unlisted address into every socket that
takes MAVLink in, while the swarm flies on the mock autopilot, and a flood.

Run it: `python -m hil_tests.faults.fuzz [--seconds 20] [--rate 2000] [--flood-rate 10000]
[--flood-ports 1500] [--speedup 1] [--json]`; `hil_tests/faults/test_fuzz_campaign.py` runs it
small in `make test`. Three flights, each beside the same flight without fuzz:

- **relay**: one bridge flies the demo's three vehicles (ArduPilot flavour, TCP links) with two
  GCS outputs: udpout to a GCS of the campaign's, udpin with that GCS admitted by address (or,
  signed, by the GCS key). The fuzzer, at 127.0.0.7 (not on any list), sends into both: the
  udpin port, and the udpout socket's own address (which its kernel filters);
- **per drone**: three `gasswarm fly --vehicle` bridges, signed, each with its own link on one
  mavlink-router network (../shared/mavlink-router) with the vehicles; the fuzzer sends into the
  router's mesh port (as a stranger on the radio) and straight into each bridge's own port;
- **flood**: the relay flight on PX4 (UDP links), `--flood-rate` datagrams a second from
  `--flood-ports` source ports into the GCS udpin port and every vehicle link's port.

Frames: every common message type with random field values (some signed with a random key, some
claiming the bridge's sysid 255 or a vehicle's), valid commands with bytes flipped, truncated
and joined frames, garbage. Per flight: frames tried; frames that reached a vehicle (the mock's
accepted messages, by type, beyond what the bridges sent it: must be 0); bridge exceptions (must
be 0); the setpoint gaps (p99, worst; wall ms at the flight's speed-up) against the same flight
without fuzz.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

os.environ.setdefault("MAVLINK20", "1")

from gasswarm.bridge.runner import SwarmRunner  # noqa: E402
from gasswarm.config import parse_scenario  # noqa: E402
from gasswarm.experiments.run_report import setpoint_times  # noqa: E402
from gasswarm.mavlink.dialect import enable_signing, mavlink, signing_key  # noqa: E402
from gasswarm.mavlink.tlog import read_tlog  # noqa: E402
from gasswarm.autopilots.mock.options import MockOptions  # noqa: E402
from gasswarm.autopilots.mock.process import MockAutopilotProcess  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ROUTER = ROOT.parent / "shared" / "mavlink-router" / "mavlink-routerd"
ATTACKER = "127.0.0.7"  # on no allow-list
GCS_SYSID = 255  # the bridge's identity on its links
CAMPAIGN_GCS_SYSID = 250
EXCEPTION_MARKS = ("internal error", " loop: ", "Traceback")
COMMON = [cls for _, cls in sorted(__import__("pymavlink.dialects.v20.common", fromlist=["mavlink_map"]).mavlink_map.items())]


# ---------------------------------------------------------------- frames
def _random_value(rng: np.random.Generator, ftype: str, length: int):
    def one():
        if ftype == "float":
            return float(rng.choice([rng.normal(0, 1e3), math.nan, math.inf, -math.inf, 0.0, 3.4e38]))
        if ftype == "double":
            return float(rng.normal(0, 1e6))
        if ftype == "char":
            return bytes(rng.integers(0, 256, max(length, 1), dtype=np.uint8).tolist())
        bits = int("".join(c for c in ftype if c.isdigit()) or 8)
        signed = not ftype.startswith("uint")
        lo, hi = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2 ** bits - 1)
        return int(rng.integers(lo, hi, endpoint=True, dtype=np.int64)) if bits < 64 else int(rng.integers(0, 2 ** 62))
    if ftype == "char":
        return one()
    return [one() for _ in range(length)] if length else one()


def random_message(rng: np.random.Generator):
    """Any common message type, its fields random (NaN and inf among the floats)."""
    cls = COMMON[int(rng.integers(len(COMMON)))]
    values = []
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
        length = cls.array_lengths[cls.ordered_fieldnames.index(name)]
        values.append(_random_value(rng, ftype, length))
    return cls(*values)


def _encoder(rng: np.random.Generator, vehicle_sysids: list[int]):
    sysid = int(rng.choice([GCS_SYSID, CAMPAIGN_GCS_SYSID, *vehicle_sysids, int(rng.integers(1, 256))]))
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=int(rng.choice([1, 190, 191, int(rng.integers(0, 256))])))
    if rng.random() < 0.25:  # signed, with a key nobody has
        enable_signing(mav, bytes(rng.integers(0, 256, 32, dtype=np.uint8).tolist()))
    return mav


def fuzz_frames(rng: np.random.Generator, n: int, vehicle_sysids: list[int]) -> list[bytes]:
    out = []
    valid = []
    for sysid in vehicle_sysids:  # what a GCS or a bridge would send: arm, disarm, mode, setpoint
        mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=190)
        valid += [mav.command_long_encode(sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0).pack(mav),
                  mav.command_long_encode(sysid, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 9, 0, 0, 0, 0, 0).pack(mav),
                  mav.set_position_target_local_ned_encode(0, sysid, 1, 1, 0x0DC7, 0, 0, 0, 20, 0, 0, 0, 0, 0, 0, 0).pack(mav)]
    while len(out) < n:
        r = rng.random()
        if r < 0.45:
            mav = _encoder(rng, vehicle_sysids)
            try:
                out.append(bytes(random_message(rng).pack(mav)))
            except Exception:  # noqa: BLE001 - a value pymavlink cannot pack: skip it
                continue
        elif r < 0.65:  # a valid command, some bytes flipped
            b = bytearray(valid[int(rng.integers(len(valid)))])
            for _ in range(int(rng.integers(1, 4))):
                b[int(rng.integers(len(b)))] = int(rng.integers(256))
            out.append(bytes(b))
        elif r < 0.75:
            out.append(bytes(valid[int(rng.integers(len(valid)))]))  # as a bridge sends it, from a stranger
        elif r < 0.85:  # truncated
            b = valid[int(rng.integers(len(valid)))]
            out.append(bytes(b[: int(rng.integers(1, len(b)))]))
        elif r < 0.92:  # two joined
            out.append(bytes(valid[int(rng.integers(len(valid)))] + out[-1] if out else valid[0]))
        else:
            out.append(bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tolist()))
    return out


# ---------------------------------------------------------------- the sender (its own process)
def send(targets: list[tuple[str, int]], rate_hz: float, seconds: float, ports: int, seed: int, source: str,
         vehicle_sysids: list[int], garbage_only: bool = False) -> dict:
    """Send for `seconds` at `rate_hz` datagrams a second, spread over `ports` source sockets and
    the targets; returns what was sent."""
    rng = np.random.default_rng(seed)
    frames = ([bytes(rng.integers(0, 256, 40, dtype=np.uint8).tolist()) for _ in range(256)] if garbage_only
              else fuzz_frames(rng, 4000, vehicle_sysids))
    socks = []
    for _ in range(ports):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind((source, 0))
        s.setblocking(False)
        socks.append(s)
    sent = dropped = 0
    start = time.monotonic()
    k = 0
    while (now := time.monotonic()) - start < seconds:
        due = int((now - start) * rate_hz) - sent - dropped
        for _ in range(min(due, 2000)):
            try:
                socks[k % ports].sendto(frames[k % len(frames)], targets[k % len(targets)])
                sent += 1
            except OSError:  # a full buffer, an ICMP unreachable: counted, not resent
                dropped += 1
            k += 1
        time.sleep(0.002)
    for s in socks:
        s.close()
    return {"frames": sent, "send_errors": dropped, "seconds": round(time.monotonic() - start, 2)}


class Fuzzer:
    """The sender as a child process (its own GIL: the bridge's timing is the bridge's)."""

    def __init__(self, targets, rate_hz, seconds, ports=16, seed=0, source=ATTACKER, vehicle_sysids=(1, 2, 3),
                 garbage_only=False) -> None:
        spec = json.dumps({"targets": [list(t) for t in targets], "rate_hz": rate_hz, "seconds": seconds,
                           "ports": ports, "seed": seed, "source": source, "vehicle_sysids": list(vehicle_sysids),
                           "garbage_only": garbage_only})
        self.proc = subprocess.Popen([sys.executable, "-m", "hil_tests.faults.fuzz", "--send", spec], cwd=ROOT,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def result(self, timeout_s: float = 120.0) -> dict:
        out, err = self.proc.communicate(timeout=timeout_s)
        if self.proc.returncode != 0:
            raise RuntimeError(f"fuzzer failed: {err[-2000:]}")
        return json.loads(out.strip().splitlines()[-1])


# ---------------------------------------------------------------- measuring a flight
def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sent_by_bridge(tlog: Path, sysid: int) -> dict[str, int]:
    """What the bridge itself put on one vehicle's link, by type, from its .tlog: its own
    messages (sysid 255) and its companion's shared readings (the vehicle's sysid, compid 191).
    Not what it relayed for a GCS (sent under the GCS's ids): if the relay let a fuzz frame
    through, it shows as a surplus."""
    out: dict[str, int] = {}
    for m in read_tlog(tlog):
        src = (m.get_srcSystem(), m.get_srcComponent())
        if src[0] == GCS_SYSID or src == (sysid, 191):
            out[m.get_type()] = out.get(m.get_type(), 0) + 1
    return out


def reached(mock_vehicles: list[dict], tlogs: dict[int, Path]) -> int:
    """Messages each vehicle took in beyond those its own link's bridge sent it, by type (its
    TCP link loses nothing, so any surplus came from elsewhere)."""
    total = 0
    for v in mock_vehicles:
        sent = sent_by_bridge(tlogs[v["sysid"]], v["sysid"]) if v["sysid"] in tlogs else {}
        total += sum(max(0, n - sent.get(kind, 0)) for kind, n in v["input"]["accepted"].items())
    return total


def gap_figures(tlogs: list[Path]) -> dict:
    gaps = []
    for path in tlogs:
        t = setpoint_times(list(read_tlog(path)), GCS_SYSID)
        if len(t) > 1:
            gaps.append(np.diff(t))
    g = np.concatenate(gaps) if gaps else np.zeros(1)
    return {"setpoint_gap_p99_ms": round(float(np.percentile(g, 99)) * 1000, 1),
            "setpoint_gap_worst_ms": round(float(g.max()) * 1000, 1), "setpoints": int(sum(len(x) + 1 for x in gaps))}


def exceptions(lines: list[str]) -> int:
    return sum(any(mark in line for mark in EXCEPTION_MARKS) for line in lines)


def demo(out_dir: Path, flavour: str, speedup: float) -> dict:
    data = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    data["autopilot"].update(flavour=flavour, speedup=speedup)
    data["autopilot"].pop("base_port", None)
    data["output"]["dir"] = str(out_dir)
    return data


# ---------------------------------------------------------------- the flights
def relay_flight(out_dir: Path, fuzz: dict | None, flavour: str = "ardupilot", speedup: float = 1.0,
                 flood: dict | None = None, signed: bool = False, cruise_mps: float = 0.5) -> dict:
    """One bridge, three vehicles, two GCS outputs; the fuzzer (or the flood) from ATTACKER once
    every vehicle seeks. `signed`: the vehicles' links and the GCS signed (the relay then reads
    strangers' frames to check them, within its budget). Returns the flight's figures."""
    from hil_tests.conftest import free_base_port

    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.2)
    udpin = free_udp_port()
    data = demo(out_dir, flavour, speedup)
    # a quarter of the demo's cruise speed: a longer flight for the fuzz to hit. Since the others
    # end at their stand-off seconds after the finder (issue 26; issue 28: waiting near the
    # finder, held back or not), the demo at 5x was over in about 8 s of wall time, and a fuzzer
    # started late on a loaded machine hit a relay already closed (no frame refused, CI at
    # 9160c84, at half the demo's speed)
    data["controller"]["speed_mps"] = cruise_mps
    data["autopilot"]["base_port"] = free_base_port(3, "tcp" if flavour == "ardupilot" else "udp")
    data["gcs"] = {"outputs": [f"udpout:127.0.0.1:{gcs.getsockname()[1]}", f"udpin:127.0.0.1:{udpin}"],
                   "allow_from": [f"127.0.0.1:{gcs.getsockname()[1]}"]}
    gcs_key = None
    if signed:
        for v in data["vehicles"]:
            v["signing"] = {"passphrase": f"the key of {v['name']}"}
        data["gcs"] = {"outputs": data["gcs"]["outputs"], "signing": {"passphrase": "the ground station's"}}
        gcs_key = signing_key(passphrase="the ground station's")
    logs: list[str] = []
    runner = SwarmRunner(parse_scenario(data), live=False, log=logs.append)
    out: dict = {}
    thread = threading.Thread(target=lambda: out.update(summary=runner.run()), daemon=True)
    thread.start()
    stop = threading.Event()

    def keep_admitted():  # the campaign's GCS: a heartbeat a second into the udpin output
        mav = mavlink.MAVLink(None, srcSystem=CAMPAIGN_GCS_SYSID, srcComponent=190)
        if gcs_key is not None:
            enable_signing(mav, gcs_key)
        while not stop.is_set():
            gcs.sendto(mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4).pack(mav),
                       ("127.0.0.1", udpin))
            try:
                while True:
                    gcs.recvfrom(65536)
            except (socket.timeout, OSError):
                pass
            stop.wait(1.0)

    keeper = threading.Thread(target=keep_admitted, daemon=True)
    keeper.start()
    sender = None
    try:
        deadline = time.monotonic() + 120
        while not (len(runner.runs) == 3 and all(r.phase == "seeking" for r in runner.runs)):
            if not thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError(f"the swarm never began its seek: {logs[-5:]}")
            time.sleep(0.05)
        targets = [("127.0.0.1", udpin), runner.gcs.local_addresses()[data["gcs"]["outputs"][0]]]
        if flood is not None:  # the vehicle links' own ports too (PX4: the bridge listens on UDP)
            targets += [("127.0.0.1", int(r.link.connection.rsplit(":", 1)[1])) for r in runner.runs
                        if r.link.connection.startswith("udpin:")]
            sender = Fuzzer(targets, flood["rate_hz"], flood["seconds"], ports=flood["ports"], seed=1,
                            garbage_only=True)
        elif fuzz is not None:
            sender = Fuzzer(targets, fuzz["rate_hz"], fuzz["seconds"], seed=fuzz.get("seed", 0))
        sent = sender.result() if sender is not None else {"frames": 0}
        thread.join(timeout=600)
    finally:
        stop.set()
        if sender is not None and sender.proc.poll() is None:
            sender.proc.kill()
        runner.abort.set()
        thread.join(timeout=60)
        gcs.close()
    summary = out["summary"]
    sysid_of = {v.name: v.sysid for v in runner.cfg.vehicles}
    tlogs = {sysid_of[name]: Path(p) for name, p in summary["tlogs"].items()}
    outcomes = sorted(v["outcome"] for v in summary["vehicles"])
    # over UDP (PX4) a datagram may be lost: the count is then a lower bound
    return {"flight": f"relay ({flavour}{', signed' if signed else ''})", "frames_tried": sent["frames"],
            "reached_a_vehicle": reached(summary["autopilot"]["vehicles"], tlogs),
            "bridge_exceptions": exceptions(logs) + sum(v["error"] is not None for v in summary["vehicles"]),
            **gap_figures(list(tlogs.values())),
            "stream_gaps": sum(v["link_counters"]["stream_gaps"] for v in summary["vehicles"]), "outcomes": outcomes,
            "gcs_refused": summary["gcs"]["refused"], "gcs_clients": summary["gcs"]["clients"],
            "gcs_forwarded": summary["gcs"]["to_vehicles"],
            "link_foreign_address": sum(v["link_counters"]["foreign_address"] for v in summary["vehicles"])}


def per_drone_flight(out_dir: Path, fuzz: dict | None, speedup: float = 1.0) -> dict:
    """Three signed `gasswarm fly --vehicle` bridges and three mock vehicles on one mavlink-router
    network; the fuzzer into the router's mesh port and each bridge's own port."""
    data = demo(out_dir, "ardupilot", speedup)
    for v in data["vehicles"]:
        v["signing"] = {"passphrase": f"the key of {v['name']}"}
    cfg = parse_scenario(data)
    keys = {v.sysid: v.signing.key() for v in cfg.vehicles}
    from hil_tests.conftest import free_base_port

    mock = MockAutopilotProcess(MockOptions(flavour="ardupilot", speedup=speedup, transport="tcp",
                                            base_port=free_base_port(3, "tcp")),
                                [v.start_ne_m for v in cfg.vehicles], [v.sysid for v in cfg.vehicles],
                                cfg.origin.build(), keys)
    ports = mock.start()
    router, bridges, sender, results = None, [], None, []
    try:
        bridge_ports = [free_udp_port() for _ in cfg.vehicles]
        mesh = free_udp_port()
        router = subprocess.Popen([str(ROUTER), "-t", "0",
                                   *sum((["-p", p["connection"].split(":", 1)[1]] for p in ports), []),
                                   *sum((["-e", f"127.0.0.1:{p}"] for p in bridge_ports), []), f"127.0.0.1:{mesh}"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        data = dict(data, autopilot={"kind": "external", "speedup": speedup})
        data["vehicles"] = [dict(v, connection=f"udpin:127.0.0.1:{p}") for v, p in zip(data["vehicles"], bridge_ports)]
        data["output"] = dict(data["output"], dir=str(out_dir))
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / "swarm.yaml"
        path.write_text(yaml.safe_dump(data))
        bridges = [subprocess.Popen([sys.executable, "-m", "gasswarm", "fly", str(path), "--vehicle", v["name"],
                                     "--json", "--no-live"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    cwd=ROOT) for v in data["vehicles"]]
        if fuzz is not None:
            time.sleep(fuzz.get("after_s", 20.0) / speedup)  # into the seek (the take-off takes ~15 s)
            targets = [("127.0.0.1", mesh)] + [("127.0.0.1", p) for p in bridge_ports]
            sender = Fuzzer(targets, fuzz["rate_hz"], fuzz["seconds"], seed=fuzz.get("seed", 0))
        results = [b.communicate(timeout=600) for b in bridges]
        sent = sender.result() if sender is not None else {"frames": 0}
    finally:
        for b in bridges:
            if b.poll() is None:
                b.kill()
        if sender is not None and sender.proc.poll() is None:
            sender.proc.kill()
        if router is not None:
            router.terminate()
            router.wait(timeout=10)
        mock.stop()
    summaries, stderr, failed = [], [], []
    for b, (out, err) in zip(bridges, results):
        stderr += err.splitlines()
        try:
            summaries.append(json.loads(out))
        except ValueError:
            failed.append(err[-1500:])
    sysid_of = {v.name: v.sysid for v in cfg.vehicles}
    tlogs = {sysid_of[name]: Path(p) for s in summaries for name, p in s["tlogs"].items()}
    vehicles = [s["vehicles"][0] for s in summaries]
    rejected = {k: sum(v["input"][k] for v in (mock.stats or {}).get("vehicles", []))
                for k in ("unsigned_rejected", "bad_signature", "bad_data")}
    return {"flight": "per drone (signed, mavlink-router)", "frames_tried": sent["frames"],
            "reached_a_vehicle": reached((mock.stats or {}).get("vehicles", []), tlogs),
            "bridge_exceptions": exceptions(stderr) + len(failed), "bridges_failed": failed,
            "vehicle_errors": [v["error"] for v in vehicles if v["error"] is not None],
            **gap_figures(list(tlogs.values())), "stream_gaps": sum(v["link_counters"]["stream_gaps"] for v in vehicles),
            "outcomes": sorted(v["outcome"] for v in vehicles), "vehicle_rejected": rejected,
            "peers_heard": [len(v["readings_heard"]) for v in vehicles],
            "link_refused": {k: sum(v["link_counters"][k] for v in vehicles)
                             for k in ("unsigned_rejected", "bad_signature", "foreign_address", "unknown_peer")}}


def campaign(seconds: float, rate_hz: float, flood_rate_hz: float, flood_ports: int, speedup: float,
             flights: tuple[str, ...] = ("relay", "per_drone", "flood")) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="gasswarm-fuzz-") as tmp:
        tmp = Path(tmp)
        fuzz = {"rate_hz": rate_hz, "seconds": seconds}
        if "relay" in flights:
            for signed in (False, True):
                for label, f in (("without fuzz", None), ("fuzzed", fuzz)):
                    rows.append({**relay_flight(tmp / f"relay-{signed}-{label}", f, speedup=speedup, signed=signed),
                                 "case": label})
        if "per_drone" in flights and ROUTER.exists():
            for label, f in (("without fuzz", None), ("fuzzed", fuzz)):
                rows.append({**per_drone_flight(tmp / f"drone-{label}", f, speedup=speedup), "case": label})
        if "flood" in flights:
            flood = {"rate_hz": flood_rate_hz, "seconds": seconds, "ports": flood_ports}
            for label, f in (("without flood", None), (f"flood {flood_rate_hz:g}/s from {flood_ports} ports", flood)):
                rows.append({**relay_flight(tmp / f"flood-{label[:5]}", None, flavour="px4", speedup=speedup, flood=f),
                             "case": label})
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| flight | case | frames tried | reached a vehicle | bridge exceptions | setpoint gap p99 | worst | outcomes |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['flight']} | {r['case']} | {r['frames_tried']} | {r['reached_a_vehicle']} | "
                     f"{r['bridge_exceptions']} | {r['setpoint_gap_p99_ms']} ms | {r['setpoint_gap_worst_ms']} ms | "
                     f"{', '.join(r['outcomes'])} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=20.0, help="fuzz (and flood) this long, wall s")
    p.add_argument("--rate", type=float, default=2000.0, help="fuzz frames a second")
    p.add_argument("--flood-rate", type=float, default=10000.0)
    p.add_argument("--flood-ports", type=int, default=1500)
    p.add_argument("--speedup", type=float, default=1.0, help="the mock's speed-up (gaps are wall ms)")
    p.add_argument("--flights", default="relay,per_drone,flood")
    p.add_argument("--json", action="store_true")
    p.add_argument("--send", help=argparse.SUPPRESS)  # the sender child: a JSON spec
    args = p.parse_args(argv)
    if args.send:
        spec = json.loads(args.send)
        print(json.dumps(send([tuple(t) for t in spec["targets"]], spec["rate_hz"], spec["seconds"], spec["ports"],
                              spec["seed"], spec["source"], spec["vehicle_sysids"], spec["garbage_only"])))
        return 0
    rows = campaign(args.seconds, args.rate, args.flood_rate, args.flood_ports, args.speedup,
                    tuple(args.flights.split(",")))
    print(json.dumps(rows, indent=2) if args.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())

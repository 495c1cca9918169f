"""The fault campaign: the demo scenario flown on the mock autopilot under each injected fault.

Run it: `python -m hil_tests.faults.campaign [--flavour ardupilot|px4|both] [--json]`; the tests
in this folder fly the same cases and assert their expectations. Per fault it reports the
vehicles that reached the source, safety violations (the bridge's own checks, plus the mock's
ground truth of the closest approach against min_separation_m), setpoint gaps above the
autopilot's timeout (GUID_TIMEOUT 3 s / COM_OF_LOSS_T 1 s, as the mock saw them), the worst gap,
and flight-log lines lost (lines the runner wrote minus complete lines in the file: must be 0).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.bridge.mission import AT_SOURCE
from gasswarm.config import parse_scenario

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Fault:
    name: str
    faults: dict
    reach: int = 3  # vehicles expected at the source (found it, or held off by one there)
    outcomes: dict = field(default_factory=dict)  # vehicle -> expected outcome, where not at the source
    flavours: tuple[str, ...] = ("ardupilot", "px4")


# timed faults hit bravo (sysid 2) 12 s (sim) after it armed: mid-seek
FAULTS = (
    Fault("none", {}),
    Fault("20% loss + 200 ms latency", {"loss_pct": 20, "latency_ms": 200}),
    Fault("100 ms latency + 100 ms jitter", {"latency_ms": 100, "jitter_ms": 100}, flavours=("ardupilot",)),
    Fault("20% duplication", {"duplicate_pct": 20}, flavours=("ardupilot",)),
    Fault("10% reordering", {"reorder_pct": 10}, flavours=("ardupilot",)),
    Fault("5 s link drop (bravo)", {"link_drop_at_s": 12, "link_drop_s": 5, "vehicles": [2]}),
    Fault("autopilot reboot (bravo)", {"reboot_at_s": 12, "vehicles": [2]}, reach=2,
          outcomes={"bravo": "disarmed"}, flavours=("ardupilot",)),
    Fault("GPS loss 5 s (bravo)", {"gps_loss_at_s": 12, "gps_loss_s": 5, "vehicles": [2]}, reach=2,
          outcomes={"bravo": "autopilot_failsafe"}, flavours=("ardupilot",)),
    Fault("30% of commands TEMPORARILY_REJECTED", {"refuse_pct": 30}, flavours=("px4",)),
    Fault("arming DENIED", {"deny_commands": ["COMPONENT_ARM_DISARM"]}, reach=0,
          outcomes={v: "error" for v in ("alpha", "bravo", "charlie")}, flavours=("ardupilot",)),
)


def scenario(fault: Fault, flavour: str, out_dir: Path, base_port: int | None = None) -> dict:
    data = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    # speed-up 5: a scheduling hiccup on a loaded 2-core machine costs half the overshoot of 10
    data["autopilot"].update(flavour=flavour, speedup=5.0, faults=fault.faults)
    # with link latency vector-sum weaves across the plume (each heading acts on an old
    # position) and takes longer: room for that, the demo's 120 s is for a clean link
    data["flight"]["max_flight_time_s"] = 300.0
    if base_port:
        data["autopilot"]["base_port"] = base_port
    data["output"]["dir"] = str(out_dir)
    return data


def fly(fault: Fault, flavour: str, out_dir: Path, base_port: int | None = None) -> dict:
    cfg = parse_scenario(scenario(fault, flavour, out_dir, base_port), f"demo + {fault.name}")
    messages: list[str] = []
    t0 = time.monotonic()
    summary = SwarmRunner(cfg, live=False, log=messages.append).run()
    lines = Path(summary["flight_log"]).read_text().splitlines()
    complete = 0
    for line in lines:
        json.loads(line)  # a torn or corrupt line raises here
        complete += 1
    ap = summary["autopilot"] or {"vehicles": [], "min_separation": {"distance_m": None}}
    closest = ap["min_separation"]["distance_m"]
    too_close = closest is not None and closest < cfg.safety.min_separation_m
    return {
        "fault": fault.name, "flavour": flavour,
        "reached": sum(v["outcome"] in AT_SOURCE for v in summary["vehicles"]),
        "vehicles": len(summary["vehicles"]),
        "outcomes": {v["vehicle"]: v["outcome"] for v in summary["vehicles"]},
        "errors": {v["vehicle"]: v["error"] for v in summary["vehicles"] if v["error"]},
        "safety_violations": sum(sum(v["safety_violations"].values()) for v in summary["vehicles"]) + too_close,
        "closest_approach_m": closest,
        "setpoint_gaps_over_timeout": sum(v["setpoint_timeouts"] for v in ap["vehicles"]),
        "worst_setpoint_gap_s": max((v["max_setpoint_gap_s"] for v in ap["vehicles"]), default=None),
        "link_losses": sum(v["link_losses"] for v in summary["vehicles"]),
        "log_lines_lost": summary["log_lines"] - complete,
        "mock_errors": sum(v["errors"] for v in ap["vehicles"]),  # messages the mock failed to handle
        "landed": sum(v["landed"] for v in summary["vehicles"]),
        "longest_seek_s": max(v["time_s"] for v in summary["vehicles"]),
        "wall_s": round(time.monotonic() - t0, 1),
        "messages": messages,
    }


def cases(flavour: str = "both") -> list[tuple[Fault, str]]:
    return [(f, fl) for f in FAULTS for fl in f.flavours if flavour in ("both", fl)]


def table(rows: list[dict]) -> str:
    head = ("| fault | autopilot | reached source | safety violations | closest approach | setpoint gaps > timeout "
            "| worst gap | link losses | log lines lost | longest seek | outcomes |")
    out = [head, "|---" * (head.count("|") - 1) + "|"]
    for r in rows:
        odd = {k: v for k, v in r["outcomes"].items() if v not in AT_SOURCE}
        out.append(f"| {r['fault']} | {r['flavour']} | {r['reached']}/{r['vehicles']} | {r['safety_violations']} "
                   f"| {r['closest_approach_m']} m | {r['setpoint_gaps_over_timeout']} | {r['worst_setpoint_gap_s']} s "
                   f"| {r['link_losses']} | {r['log_lines_lost']} | {r['longest_seek_s']:.0f} s "
                   f"| {odd or 'all at the source'} |")
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="fly the demo under each injected fault")
    p.add_argument("--flavour", choices=("ardupilot", "px4", "both"), default="both")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for fault, flavour in cases(args.flavour):
            print(f"flying: {fault.name} ({flavour})", file=sys.stderr, flush=True)
            rows.append(fly(fault, flavour, Path(tmp)))
    if args.json:
        print(json.dumps([{k: v for k, v in r.items() if k != "messages"} for r in rows], indent=2))
    else:
        print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())

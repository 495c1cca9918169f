"""One bridge for the swarm against one bridge per drone, side by side in one run.

Flies the demo's three vehicles on a three-vehicle mock autopilot (ArduPilot flavour, speed-up
5) twice: once from one `SwarmRunner` process, once as three `gasswarm fly --vehicle`
processes whose links MAVProxy joins (each hears the others' positions through it). Prints
each vehicle's outcome, final distance and closest approach, and the mock's ground-truth
closest approach of any two vehicles (ground included) for each way.

Run: `python bench/bridge_per_drone.py [--runs 2]` (needs MAVProxy: `make test` installs it)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gasswarm.bridge.runner import SwarmRunner  # noqa: E402
from gasswarm.config import parse_scenario  # noqa: E402
from gasswarm.autopilots.mock.autopilot import MockAutopilot  # noqa: E402
from gasswarm.autopilots.mock.options import MockOptions  # noqa: E402
from hil_tests.conftest import free_base_port  # noqa: E402
from hil_tests.test_bridge_per_drone import fly_per_drone  # noqa: E402

SPEEDUP = 5.0


def mock_for(cfg) -> MockAutopilot:
    options = MockOptions(flavour="ardupilot", speedup=SPEEDUP, transport="tcp", base_port=free_base_port(3, "tcp"))
    return MockAutopilot(3, options, origin=cfg.origin.build(), spawn_ne_m=[v.start_ne_m for v in cfg.vehicles],
                         sysids=[v.sysid for v in cfg.vehicles]).start()


def one_process(data: dict, tmp: Path) -> tuple[list[dict], float]:
    cfg = parse_scenario(data)
    mock = mock_for(cfg)
    try:
        run = dict(data, autopilot={"kind": "external", "speedup": SPEEDUP},
                   vehicles=[dict(v, connection=p.connection) for v, p in zip(data["vehicles"], mock.ports)],
                   output=dict(data["output"], dir=str(tmp)))
        summary = SwarmRunner(parse_scenario(run), live=False, log=lambda m: None).run()
    finally:
        mock.stop()
    return summary["vehicles"], mock.stats()["min_separation"]["distance_m"]


def per_drone(data: dict, tmp: Path) -> tuple[list[dict], float]:
    cfg = parse_scenario(data)
    mock = mock_for(cfg)
    try:
        summaries = fly_per_drone(data, [p.connection for p in mock.ports], tmp, SPEEDUP)
    finally:
        mock.stop()
    return [s["vehicles"][0] for s in summaries], mock.stats()["min_separation"]["distance_m"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=1)
    args = ap.parse_args()
    data = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    print(f"{'way':>12} {'run':>3} {'vehicle':>8} {'outcome':>13} {'final m':>7} {'closest m':>9} {'truth m':>7}")
    for k in range(args.runs):
        for label, fly in (("one process", one_process), ("per drone", per_drone)):
            with tempfile.TemporaryDirectory() as tmp:
                vehicles, truth = fly(data, Path(tmp))
            for v in vehicles:
                print(f"{label:>12} {k + 1:>3} {v['vehicle']:>8} {v['outcome']:>13} {v['final_distance_m']:7.2f} "
                      f"{v['closest_approach_m'] or float('nan'):9.3f} {truth:7.3f}")


if __name__ == "__main__":
    main()

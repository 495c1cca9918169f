"""Many real autopilots in one flight: ten ArduCopter SITL instances, five PX4 SIH, started by
the runner and flown from one bridge (issue 26). Every vehicle ends its seek at the source, at a
stand-off in the queue behind it, or without progress (it started outside the plume), and no
two came closer than min_separation_m at any time, by the autopilots' own positions in the
.tlogs (on the ground too)."""

from pathlib import Path

import pytest

from gasswarm.bridge.mission import AT_SOURCE
from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario
from gasswarm.experiments.run_report import pair_distances, tlog_tracks
from gasswarm.mavlink.tlog import read_tlog
from hil_tests.sitl.conftest import sitl_config

pytestmark = pytest.mark.xdist_group("fixed_ports")  # SITL's own ports, as test_sitl_swarm.py

# rows across the plume, 6 m apart along it (the edges start outside it), across it 3 m apart on
# ArduCopter and 4 m on PX4: its config keeps 4 m (min_separation_m 2 and a 2 m buffer), and five
# started 3 m apart pushed each other aside from the start; in one loaded CI run none got nearer
# than 23 m, each ending no_progress beside another
ROWS_E_M = {"ardupilot": (28.0, 34.0), "px4": (30.0,)}
ACROSS_N_M = {"ardupilot": (-6.0, -3.0, 0.0, 3.0, 6.0), "px4": (-8.0, -4.0, 0.0, 4.0, 8.0)}


def many(flavour: str, tmp_path: Path) -> dict:
    starts = [(n, e) for e in ROWS_E_M[flavour] for n in ACROSS_N_M[flavour]]
    vehicles = [{"name": f"v{k:02d}", "sysid": k + 1, "start_ne_m": list(s)} for k, s in enumerate(starts)]
    data = sitl_config(flavour, tmp_path, vehicles=vehicles, flight={"max_flight_time_s": 90.0})
    # both at 1x: ten ArduCopter at 5x beside the rest of the suite starved, and missed their
    # COMMAND_ACKs (the bridge's waits count wall seconds times the speed-up); and they starved
    # the other worker's timed mock flights
    data["autopilot"]["speedup"] = 1.0
    return data


@pytest.mark.parametrize("flavour,count", [("ardupilot", 10), ("px4", 5)])
def test_a_swarm_of_real_autopilots_keeps_apart(tmp_path, flavour, count):
    cfg = parse_scenario(many(flavour, tmp_path))
    assert len(cfg.vehicles) == count
    summary = SwarmRunner(cfg, live=False, log=lambda m: None).run()
    vehicles = summary["vehicles"]
    print({v["vehicle"]: (v["outcome"], v["final_distance_m"], v["held_off_by"]) for v in vehicles})
    for v in vehicles:
        assert v["error"] is None, v
        assert v["outcome"] in (*AT_SOURCE, "no_progress"), v
        # by the autopilot's land detector: PX4 SIH's altitude estimate wanders on the ground
        # (0.5-1.6 m), and a disarmed vehicle read above the 0.3 m the height alone asks
        assert v["landed"], v
        assert not v["safety_violations"], v
    assert sum(v["outcome"] == "source_found" for v in vehicles) >= 1
    # ground truth: every pair, the whole run (take-off and landing too), from the positions
    # each autopilot sent
    sysids = {v.name: v.sysid for v in cfg.vehicles}
    logged = {n: list(read_tlog(Path(summary["tlogs"][n]))) for n in sysids}
    pairs = pair_distances(tlog_tracks(logged, sysids, cfg.origin.build(), cfg.autopilot.speedup))  # 1x
    assert len(pairs) == count * (count - 1) // 2
    closest = min(float(d.min()) for _, d in pairs.values())
    print(f"closest pair {closest:.2f} m")
    assert closest >= cfg.safety.min_separation_m, closest

"""Load: one bridge process flying a swarm on the mock autopilot (its own process), real time.

For each swarm size (default 5 and 50 vehicles, measured side by side in one run) the vehicles
take off and seek by vector-sum with the safety envelope on (separation included), 10 Hz control
and 10 Hz setpoints, for `--seek-s` seconds. Reported per size:
- achieved setpoint rate per vehicle (setpoints the mock received while following them / time),
- decisions per second per vehicle (setpoints that carried a fresh decision of its control loop;
  the rest are the link's backstop repeating the last one, zero once it is older than
  command_max_age_s: `stale`, the setpoints so sent): a saturated control loop shows here, where
  the setpoint rate still reads 10 Hz,
- worst setpoint gap the mock saw in flight (issue 26's targets at 250 vehicles: < 300 ms),
- CPU share of the bridge process and of the mock process (per core: 100 % = one core), and
  of the bridge's two loops (the I/O loop of every link, the control loop of every decision),
- sensor-to-setpoint latency percentiles: from the sensor read to the setpoint carrying the
  decision leaving the socket (target p99 < 20 ms), the bridge and the mock at most 50 % of a
  core each. One bridge flies at most 254 vehicles: MAVLink's system ids on one network.

Run: `python bench/swarm_load.py [--sizes 5,50] [--seek-s 40] [--tlog on|off|both] [--networks 2]`
(500 vehicles: `--sizes 250 --networks 2`, two networks of 250 at once, a mock and a bridge each).
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario

ROOT = Path(__file__).resolve().parents[1]
TICKS_PER_S = os.sysconf("SC_CLK_TCK")
MAX_VEHICLES = 254  # MAVLink system ids 1-254 (255: the ground station) on one network
NETWORK_PORT_STRIDE = 300  # --networks: each network's mock this many ports above the one before


def scenario(n: int, seek_s: float, out_dir: str, tlog: bool = True, network: int = 0) -> dict:
    data = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    cols = int(np.ceil(np.sqrt(n)))
    # a grid 8 m apart downwind of the source; the fence is widened to hold it
    data["vehicles"] = [{"name": f"v{i:02d}", "sysid": i + 1,
                         "start_ne_m": [8.0 * (i % cols) - 4.0 * (cols - 1), 30.0 + 8.0 * (i // cols)]}
                        for i in range(n)]
    data["autopilot"].update(speedup=1.0, ekf_ready_s=2.0)
    if network:  # another network's mock: ports of its own (UDP 14540 + 300 k + i)
        data["autopilot"]["base_port"] = 14540 + NETWORK_PORT_STRIDE * network
    data["flight"]["max_flight_time_s"] = seek_s
    data["safety"]["geofence"] = {"kind": "circle", "centre_ne_m": [0.0, 40.0], "radius_m": 40.0 + 8.0 * cols}
    data["output"]["dir"] = out_dir
    data["output"]["tlog"] = tlog
    return data


def _thread_cpu_s(loop) -> float:
    """CPU seconds of a LoopThread's thread, from /proc (asking the loop itself waits behind
    everything it has queued: a saturated loop did not answer in 5 s at 500 vehicles)."""
    tid = loop._thread.native_id
    fields = Path(f"/proc/self/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS_PER_S


def _cpu_s(pid: int | None = None) -> float:
    if pid is None:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS_PER_S  # utime, stime


class _Sampler(SwarmRunner):
    """The runner, with CPU sampled over the seek phase only (take-off excluded)."""

    def _watch(self, threads):
        mock_pid = self.mock_process.proc.pid if self.mock_process else None
        while not all(r.phase in ("seeking", "failed", "landed", "lost", "handed over") for r in self.runs):
            time.sleep(0.05)
        t0, c0 = time.monotonic(), _cpu_s()
        m0 = _cpu_s(mock_pid) if mock_pid else 0.0
        io0, ctl0 = _thread_cpu_s(self.io), _thread_cpu_s(self.control)
        while any(r.phase == "seeking" for r in self.runs):
            time.sleep(0.1)
            t1, c1 = time.monotonic(), _cpu_s()
            m1 = _cpu_s(mock_pid) if mock_pid else 0.0
            io1, ctl1 = _thread_cpu_s(self.io), _thread_cpu_s(self.control)
        dt = t1 - t0
        self.cpu = {"seconds": dt, "bridge": (c1 - c0) / dt, "mock": (m1 - m0) / dt,
                    "io_loop": (io1 - io0) / dt, "control_loop": (ctl1 - ctl0) / dt}
        super()._watch(threads)


def measure(n: int, seek_s: float, tlog: bool = True, network: int = 0) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cfg = parse_scenario(scenario(n, seek_s, tmp, tlog, network), f"{n}-vehicle load")
        runner = _Sampler(cfg, live=False, log=lambda m: None)
        summary = runner.run()
    ap = summary["autopilot"]
    lat = np.concatenate([np.fromiter(r.link.counters.command_to_setpoint_s, float) for r in runner.runs]) * 1e3
    seek = np.array([v["time_s"] for v in summary["vehicles"]])
    setpoints = np.array([v["setpoints"] for v in ap["vehicles"]])
    # a setpoint with a decision behind it carries its latency sample; the backstop's repeats none
    decisions = np.array([len(r.link.counters.command_to_setpoint_s) for r in runner.runs])
    errors = [v["error"] for v in summary["vehicles"] if v["error"]]
    return {"vehicles": n, "network": network, "tlog": tlog, "errors": len(errors), "first_error": errors[0] if errors else None,
            "setpoint_rate_hz": float(np.median(setpoints / np.maximum(seek, 1e-9))),
            "setpoint_rate_min_hz": float(np.min(setpoints / np.maximum(seek, 1e-9))),
            "decision_rate_hz": float(np.median(decisions / np.maximum(seek, 1e-9))),
            "decision_rate_min_hz": float(np.min(decisions / np.maximum(seek, 1e-9))),
            "stale_setpoints": int(sum(r.link.counters.stale_commands for r in runner.runs)),
            "worst_gap_ms": 1e3 * max(v["max_setpoint_gap_s"] for v in ap["vehicles"]),
            "gaps_over_timeout": sum(v["setpoint_timeouts"] for v in ap["vehicles"]),
            "cpu_bridge_pct": 100 * runner.cpu["bridge"], "cpu_mock_pct": 100 * runner.cpu["mock"],
            "cpu_io_pct": 100 * runner.cpu["io_loop"], "cpu_control_pct": 100 * runner.cpu["control_loop"],
            "latency_p50_ms": float(np.percentile(lat, 50)), "latency_p99_ms": float(np.percentile(lat, 99)),
            "latency_max_ms": float(lat.max()), "latency_samples": int(lat.size),
            "closest_approach_m": ap["min_separation"]["distance_m"]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="5,50")
    p.add_argument("--seek-s", type=float, default=40.0)
    p.add_argument("--tlog", choices=("on", "off", "both"), default="on",
                   help="write the .tlog of every link (output.tlog); both: each size without, then with")
    p.add_argument("--networks", type=int, default=1,
                   help="this many networks at once, each its own mock and bridge process with --sizes vehicles "
                        "(500 vehicles: --sizes 250 --networks 2)")
    args = p.parse_args()
    modes = {"on": (True,), "off": (False,), "both": (False, True)}[args.tlog]
    sizes = [int(n) for n in args.sizes.split(",")]
    if max(sizes) > MAX_VEHICLES:
        p.error(f"--sizes: {max(sizes)} vehicles: one bridge flies at most {MAX_VEHICLES} (MAVLink sysids 1-254 on "
                "one network; a larger swarm is several networks, a bridge each: --networks)")
    if not 1 <= args.networks <= 4:
        p.error(f"--networks must be 1-4, got {args.networks}")
    print(f"{'vehicles':>8} {'tlog':>4} {'setpoints/s':>12} {'min':>6} {'decisions/s':>12} {'min':>6} {'stale':>6} "
          f"{'worst gap':>10} {'CPU bridge':>11} {'I/O':>5} "
          f"{'ctl':>5} {'CPU mock':>9} "
          f"{'lat p50':>8} {'p99':>7} {'max':>7} {'closest':>8} errors", flush=True)
    rows = []
    for n in sizes:
        for t in modes:
            # each row as it comes: a size that fails keeps the ones before
            for r in measure_networks(n, args.seek_s, t, args.networks):
                rows.append(r)
                _print_row(r)
    if len(rows) > 1 and args.networks == 1:
        a, b = rows[0], rows[-1]
        print(f"{b['vehicles']} vs {a['vehicles']} vehicles: bridge CPU x{b['cpu_bridge_pct'] / a['cpu_bridge_pct']:.1f}, "
              f"p99 latency x{b['latency_p99_ms'] / a['latency_p99_ms']:.1f}, "
              f"worst gap x{b['worst_gap_ms'] / a['worst_gap_ms']:.1f}")
    targets = rows[-1]
    print(f"targets at {targets['vehicles']} vehicles: decisions {targets['decision_rate_hz']:.1f}/s a vehicle "
          f"(the control rate, 10), worst gap {targets['worst_gap_ms']:.0f} ms (< 300), "
          f"p99 latency {targets['latency_p99_ms']:.1f} ms (< 20), bridge CPU {targets['cpu_bridge_pct']:.0f} % (<= 50), "
          f"mock CPU {targets['cpu_mock_pct']:.0f} % (<= 50)")
    if args.networks > 1:
        total = sum(r["vehicles"] for r in rows[-args.networks:])
        print(f"{total} vehicles on {args.networks} networks at once: the rows above, one per network")


def measure_networks(n: int, seek_s: float, tlog: bool, networks: int) -> list[dict]:
    """measure() of `networks` networks at once, each in a process of its own (a bridge each,
    as a swarm larger than one network's 254 system ids flies)."""
    if networks == 1:
        return [measure(n, seek_s, tlog)]
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(networks) as pool:
        return pool.starmap(measure, [(n, seek_s, tlog, k) for k in range(networks)])


def _print_row(r: dict) -> None:
    print(f"{r['vehicles']:>8} {'on' if r['tlog'] else 'off':>4} {r['setpoint_rate_hz']:>10.1f}Hz "
          f"{r['setpoint_rate_min_hz']:>6.1f} {r['decision_rate_hz']:>10.1f}Hz {r['decision_rate_min_hz']:>6.1f} "
          f"{r['stale_setpoints']:>6} "
          f"{r['worst_gap_ms']:>8.0f}ms {r['cpu_bridge_pct']:>10.0f}% {r['cpu_io_pct']:>4.0f}% "
          f"{r['cpu_control_pct']:>4.0f}% {r['cpu_mock_pct']:>8.0f}% "
          f"{r['latency_p50_ms']:>6.2f}ms {r['latency_p99_ms']:>5.2f}ms {r['latency_max_ms']:>5.1f}ms "
          f"{r['closest_approach_m']:>7}m {r['errors']}" + (f" ({r['first_error']})" if r["errors"] else "")
          + (f" [network {r['network']}]" if r["network"] else ""), flush=True)


if __name__ == "__main__":
    main()

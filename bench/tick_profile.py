"""Where the bridge's CPU goes per part, at each swarm size: bench/swarm_load.py's flight
sampled by py-spy (only the thread holding the GIL: the work, not the waits), each sample given
to the first part its stack is in.

Run: `python bench/tick_profile.py [--sizes 50,100,250] [--seek-s 30]` (py-spy: the dev extra).
Prints, per size, the load bench's row, then each part's share of the bridge process's samples
and its CPU per vehicle per nominal control tick (us: the part's CPU over vehicles x 10 Hz x the
seek), side by side. The whole run is sampled (take-off and landing too), so the shares are of
the run; the seek is most of it.
"""

from __future__ import annotations

import argparse
import collections
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
RATE_HZ = 50  # with --nonblocking: py-spy reads the process without pausing its 250+ threads
# (part, a frame that puts a sample in it): the first that matches, in this order
PARTS = [
    ("decide (controller)", "decide_together ("),  # a group's decisions in one call (bridge/fleet_tick.py)
    ("decide (controller)", "UntilStoppingRule.decide"),
    ("decide (controller)", ".decide (gasswarm/controllers"),
    ("neighbours (swarm picture)", "SwarmPicture."),
    ("safety envelope", "SafetyEnvelope."),
    ("sensor read", "SensorArray.read"),
    ("readings shared", "exchange_readings"),
    ("flight log", "FlightLog.write"),
    ("setpoint out (pack, tlog, send)", "SetpointStream."),
    ("telemetry in (parse, decode)", "LinkTransport._on_readable"),
    ("guidance tick, the rest", "GuidanceLoop.fly"),
    ("link supervision", "LinkSupervisor."),
    ("start, plot, summary", "SwarmRunner._finish"),
    ("start, plot, summary", "<module>"),
]


def part_of(stack: str) -> str:
    for name, frame in PARTS:
        if frame in stack:
            return name
    return "other"


def profile(n: int, seek_s: float) -> tuple[collections.Counter, int]:
    spy = shutil.which("py-spy", path=str(Path(sys.executable).parent)) or shutil.which("py-spy")
    if spy is None:
        sys.exit("py-spy is not installed: pip install py-spy (the dev extra)")
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "samples.txt"
        run = subprocess.run([spy, "record", "--gil", "--nonblocking", "-r", str(RATE_HZ), "-f", "raw", "-o", str(raw),
                              "--", sys.executable, str(HERE / "swarm_load.py"), "--sizes", str(n),
                              "--seek-s", str(seek_s)], check=True, capture_output=True, text=True)
        # the load bench's own row: a profile of a flight that failed is no profile
        rows = [ln for ln in run.stdout.splitlines() if ln.split()[:1] == [str(n)]]
        print(rows[0] if rows else run.stdout, flush=True)
        parts: collections.Counter = collections.Counter()
        for line in raw.read_text().splitlines():
            stack, count = line.rsplit(" ", 1)
            parts[part_of(stack)] += int(count)
    return parts, RATE_HZ


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="50,100,250")
    p.add_argument("--seek-s", type=float, default=30.0)
    p.add_argument("--control-hz", type=float, default=10.0, help="the scenario's control rate (per vehicle tick)")
    args = p.parse_args()
    sizes = [int(n) for n in args.sizes.split(",")]
    runs = {n: profile(n, args.seek_s) for n in sizes}
    names = list(dict.fromkeys([name for name, _ in PARTS] + ["other"]))
    print(f"{'part':34}" + "".join(f"{f'{n} share':>11}{'us/tick':>9}" for n in sizes))
    for name in names:
        row = f"{name:34}"
        for n in sizes:
            parts, rate = runs[n]
            total = sum(parts.values()) or 1
            cpu_s = parts[name] / rate
            # per vehicle per tick of the seek (the seek's ticks: n vehicles at the control rate)
            row += f"{100 * parts[name] / total:>10.1f}%{1e6 * cpu_s / (n * args.control_hz * args.seek_s):>9.0f}"
        print(row)
    print("bridge CPU seconds sampled: " + ", ".join(f"{n}: {sum(runs[n][0].values()) / RATE_HZ:.1f} s" for n in sizes))


if __name__ == "__main__":
    main()

"""Run the mock autopilot in its own process (its own GIL), as `gasswarm mock-autopilot`.

The child prints one line `READY <json>` once every socket is bound; `start()` waits for it
(bounded) and returns the connection strings, so nothing races the bind. On SIGTERM it prints
`STATS <json>` (what the mock saw: setpoint gaps, failsafes, closest approach); `stop()` keeps
it in `self.stats`.
"""

from __future__ import annotations

import json
import selectors
import signal
import subprocess
import sys
import time

from gasswarm.core.local_frame import LocalFrame
from gasswarm.autopilots.mock.options import MockOptions


class MockProcessError(RuntimeError):
    pass


class MockAutopilotProcess:
    def __init__(self, options: MockOptions, spawn_ne_m: list[tuple[float, float]], sysids: list[int],
                 origin: LocalFrame, signing_keys: dict[int, bytes] | None = None) -> None:
        self.args = [sys.executable, "-m", "gasswarm", "mock-autopilot", "--vehicles", str(len(spawn_ne_m)),
                     "--options-json", options.model_dump_json(exclude_defaults=True),
                     f"--origin={origin.lat_deg!r},{origin.lon_deg!r},{origin.alt_amsl_m!r}",
                     "--sysids", ",".join(str(s) for s in sysids)]
        for n, e in spawn_ne_m:
            self.args.append(f"--spawn={n!r},{e!r}")  # '=' so a negative value is not an option
        if signing_keys:  # on the command line of a local child: loopback test setups only
            self.args += ["--signing-keys", ",".join(f"{s}:{k.hex()}" for s, k in signing_keys.items())]
        self.proc: subprocess.Popen | None = None
        self.stats: dict | None = None

    def start(self, timeout_s: float = 20.0) -> list[dict]:
        """Start the child; returns [{'sysid': .., 'connection': ..}, ...] once it is serving."""
        # own session: a Ctrl-C at the terminal must reach the runner (which lands the swarm), not
        # kill the vehicles' autopilot under it
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout_s
        try:
            while time.monotonic() < deadline:
                if self.proc.poll() is not None:
                    raise MockProcessError(f"mock autopilot exited with {self.proc.returncode}: "
                                           f"{self.proc.stderr.read().strip()}")
                if sel.select(timeout=0.1):
                    line = self.proc.stdout.readline()
                    if line.startswith("READY "):
                        return json.loads(line[6:])["vehicles"]
        finally:
            sel.close()
        self.stop()
        raise MockProcessError(f"mock autopilot not ready within {timeout_s:g} s")

    def stop(self) -> None:
        if self.proc is None or self.proc.returncode is not None:
            return
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            out, _ = self.proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        for line in out.splitlines():
            if line.startswith("STATS "):
                self.stats = json.loads(line[6:])

    def __enter__(self) -> "MockAutopilotProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

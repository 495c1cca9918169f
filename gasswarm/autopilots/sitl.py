"""Real autopilots as local processes: ArduCopter SITL and PX4 SIH, one instance per vehicle.

`SitlSwarm.start()` starts one instance per vehicle at its home (the geodetic point of its
start), each in a temporary working directory of its own (a fresh directory is a fresh
vehicle: no eeprom or parameters from an earlier run), waits until each is serving, and
returns the connections in the same shape as the mock's (`[{'sysid', 'connection'}]`).
`stop()` ends them all; each instance's console output is kept in `log_dir`.

Ports and ids (shared/PROTOCOLS.md, the SITL docs):
- ArduCopter `-I i`: MAVLink on TCP 5760 + 10 i, `--sysid` sets SYSID_THISMAV. Ready when it
  prints "Waiting for connection" (it boots once a client connects on SERIAL0).
- PX4 SITL `-i i` with SIH: MAVLink system i + 1, offboard link sends to UDP 14540 + i. Ready
  when its startup script has returned. Its `px4-*` command links must be executables: the
  launcher makes its own links to the binary, so a read-only copy without them works too.

The binary comes from the config, else an environment variable (ARDUPILOT_SITL, PX4_SITL),
else PATH (`arducopter`, `px4`); `find_binary` says which and what to set when none is found.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ENV_BINARY = {"ardupilot": "ARDUPILOT_SITL", "px4": "PX4_SITL"}
PATH_NAME = {"ardupilot": "arducopter", "px4": "px4"}
ARDUPILOT_TCP_BASE = 5760  # + 10 * instance
PX4_OFFBOARD_UDP_BASE = 14540  # + instance
PX4_MAX_INSTANCE = 9  # instances above 9 share UDP 14549 (PROTOCOLS.md)
READY_TEXT = {"ardupilot": "Waiting for connection", "px4": "Startup script returned successfully"}
FAILED_TEXT = {"px4": "Startup script returned with return value"}


class SitlError(RuntimeError):
    """A SITL instance cannot be found, started or made ready: the message says what to do."""


def find_binary(flavour: str, configured: str | None = None) -> Path:
    """The SITL executable: `configured`, else $ARDUPILOT_SITL / $PX4_SITL, else PATH."""
    env = ENV_BINARY[flavour]
    if configured:
        where, candidate = "autopilot.binary", configured
    elif os.environ.get(env):
        where, candidate = f"${env}", os.environ[env]
    else:
        found = shutil.which(PATH_NAME[flavour])
        if found is None:
            raise SitlError(f"no {flavour} SITL binary: set autopilot.binary in the config, or the environment "
                            f"variable {env}, to the {PATH_NAME[flavour]} executable, or put it on PATH")
        where, candidate = "PATH", found
    path = Path(candidate).expanduser()
    if not path.is_file() or not os.access(path, os.X_OK):
        raise SitlError(f"{where}: {candidate!r} is not an executable file")
    return path.resolve()


@dataclass(frozen=True)
class SitlInstance:
    """One vehicle's autopilot process: where it starts and how to reach it."""

    name: str
    sysid: int
    instance: int
    home: tuple[float, float, float]  # lat_deg, lon_deg, alt_amsl_m
    connection: str


def plan_instances(flavour: str, names: list[str], sysids: list[int], homes: list[tuple[float, float, float]],
                   instance_base: int = 0) -> list[SitlInstance]:
    """Instance numbers and connections. PX4 ties the sysid to the instance (sysid = i + 1), so
    there the instance follows the sysid; ArduPilot takes any sysid on any instance."""
    out = []
    for k, (name, sysid, home) in enumerate(zip(names, sysids, homes)):
        if flavour == "px4":
            inst = sysid - 1
            if inst > PX4_MAX_INSTANCE:
                raise SitlError(f"vehicles[{k}] ({name}): sysid {sysid}: PX4 SITL instance i is sysid i + 1 "
                                f"and above instance {PX4_MAX_INSTANCE} the offboard ports collide; "
                                f"use sysids 1-{PX4_MAX_INSTANCE + 1}")
            conn = f"udpin:127.0.0.1:{PX4_OFFBOARD_UDP_BASE + inst}"
        else:
            inst = instance_base + k
            conn = f"tcp:127.0.0.1:{ARDUPILOT_TCP_BASE + 10 * inst}"
        out.append(SitlInstance(name, sysid, inst, home, conn))
    return out


class SitlSwarm:
    """Starts, restarts and stops the SITL instances of one swarm."""

    def __init__(self, flavour: str, binary: Path, instances: list[SitlInstance], speedup: float,
                 log_dir: Path, defaults: Path | None = None, etc_dir: Path | None = None,
                 ready_timeout_s: float = 60.0, model: str | None = None) -> None:
        if flavour not in ENV_BINARY:
            raise SitlError(f"autopilot.flavour: {flavour!r} is not a SITL flavour (ardupilot or px4)")
        self.flavour, self.binary, self.instances = flavour, Path(binary), instances
        self.speedup, self.log_dir, self.defaults = float(speedup), Path(log_dir), defaults
        self.ready_timeout_s = ready_timeout_s
        self.model = model or ("+" if flavour == "ardupilot" else "sihsim_quadx")
        self.etc_dir = etc_dir or (self.binary.parent.parent / "etc")
        if flavour == "px4" and not (self.etc_dir / "init.d-posix" / "rcS").is_file():
            raise SitlError(f"autopilot.etc: {str(self.etc_dir)!r} has no init.d-posix/rcS (PX4's ROMFS, the "
                            "'etc' folder of a px4_sitl build)")
        self._tmp: tempfile.TemporaryDirectory | None = None
        self._procs: dict[int, subprocess.Popen] = {}
        self._logs: dict[int, Path] = {}
        self._log_start: dict[int, int] = {}  # where each instance's latest start begins in its log
        self._bin_dir: Path | None = None

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> list[dict]:
        """Start every instance; returns [{'sysid', 'connection'}] once each is serving."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._tmp = tempfile.TemporaryDirectory(prefix=f"gasswarm-sitl-{self.flavour}-")
        if self.flavour == "px4":
            self._bin_dir = self._px4_bin_dir(Path(self._tmp.name) / "bin")
        try:
            for k in range(len(self.instances)):
                self._spawn(k)
            for k in range(len(self.instances)):
                self._wait_ready(k)
        except BaseException:
            self.stop()
            raise
        return [{"sysid": i.sysid, "connection": i.connection} for i in self.instances]

    def stop(self) -> None:
        for k in list(self._procs):
            self.kill(k)
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def kill(self, k: int) -> None:
        """End instance k (SIGTERM, then SIGKILL): the vehicle vanishes as in a crash or power loss."""
        proc = self._procs.pop(k, None)
        if proc is None or proc.poll() is not None:
            return
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()

    def restart(self, k: int) -> None:
        """Kill instance k and start it again in the same working directory (a reboot: it keeps its
        parameters), waiting until it serves again."""
        self.kill(k)
        self._spawn(k)
        self._wait_ready(k)

    def alive(self, k: int) -> bool:
        proc = self._procs.get(k)
        return proc is not None and proc.poll() is None

    def __enter__(self) -> "SitlSwarm":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ details
    def _workdir(self, k: int) -> Path:
        d = Path(self._tmp.name) / self.instances[k].name
        d.mkdir(exist_ok=True)
        return d

    def _argv_env(self, k: int) -> tuple[list[str], dict]:
        inst = self.instances[k]
        env = dict(os.environ)
        lat, lon, alt = inst.home
        if self.flavour == "ardupilot":
            argv = [str(self.binary), "--model", self.model, "--speedup", f"{self.speedup:g}",
                    f"-I{inst.instance}", "--sysid", str(inst.sysid), f"--home={lat:.8f},{lon:.8f},{alt:.2f},0"]
            if self.defaults is not None:
                argv += ["--defaults", str(self.defaults)]
            return argv, env
        env.update(PX4_SIM_MODEL=self.model, PX4_HOME_LAT=f"{lat:.8f}", PX4_HOME_LON=f"{lon:.8f}",
                   PX4_HOME_ALT=f"{alt:.2f}", PX4_SIM_SPEED_FACTOR=f"{self.speedup:g}",
                   PATH=f"{self._bin_dir}{os.pathsep}{env.get('PATH', '')}")
        argv = [str(self._bin_dir / "px4"), str(self.etc_dir), "-w", str(self._workdir(k)),
                "-i", str(inst.instance), "-d"]
        return argv, env

    def _spawn(self, k: int) -> None:
        argv, env = self._argv_env(k)
        inst = self.instances[k]
        log = self._logs.setdefault(k, self.log_dir / f"{inst.name}-{self.flavour}.log")
        with open(log, "ab") as out:
            out.write(f"--- {time.strftime('%H:%M:%S')} {' '.join(argv)}\n".encode())
            out.flush()
            self._log_start[k] = out.tell()
            # own session: a Ctrl-C at the terminal reaches the runner (which lands the swarm),
            # not the autopilots under it; stdin closed (PX4 -d reads none)
            self._procs[k] = subprocess.Popen(argv, cwd=self._workdir(k), env=env, stdin=subprocess.DEVNULL,
                                              stdout=out, stderr=subprocess.STDOUT, start_new_session=True)

    def _wait_ready(self, k: int) -> None:
        inst, log = self.instances[k], self._logs[k]
        deadline = time.monotonic() + self.ready_timeout_s
        while time.monotonic() < deadline:
            with open(log, "rb") as f:
                f.seek(self._log_start[k])
                text = f.read().decode(errors="replace")
            if READY_TEXT[self.flavour] in text:
                return
            failed = FAILED_TEXT.get(self.flavour)
            proc = self._procs[k]
            if proc.poll() is not None or (failed and failed in text):
                tail = "\n".join(text.strip().splitlines()[-8:])
                raise SitlError(f"{inst.name}: {self.flavour} SITL instance {inst.instance} "
                                f"{'exited with ' + str(proc.returncode) if proc.poll() is not None else 'failed'}"
                                f" (log {log}):\n{tail}")
            time.sleep(0.05)
        raise SitlError(f"{inst.name}: {self.flavour} SITL instance {inst.instance} not ready within "
                        f"{self.ready_timeout_s:g} s (log {log})")

    def _px4_bin_dir(self, bin_dir: Path) -> Path:
        """PX4's rcS runs `px4-<module>` commands, links to the px4 binary on PATH; a copy of the
        build may have them as plain files. Make our own links next to a link to the binary."""
        bin_dir.mkdir(parents=True)
        (bin_dir / "px4").symlink_to(self.binary)
        for entry in self.binary.parent.iterdir():
            if entry.name.startswith("px4-"):
                if entry.suffix == ".sh":
                    shutil.copy(entry, bin_dir / entry.name)
                else:
                    (bin_dir / entry.name).symlink_to(self.binary)
        return bin_dir

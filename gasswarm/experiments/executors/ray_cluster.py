"""The Ray backend (`--cluster ray`): every task a Ray task of one CPU, retried by Ray when its
worker dies (a node lost, a process killed), each attempt recorded by a small actor so the
summary and the progress bar count the retries.

Without an address it starts a Ray instance on this machine, on loopback only (Ray binds its
servers to the node's address; on Linux that is the outward one unless told this is a single
machine). With `auto` it joins the cluster `ray start` runs here; with HOST:PORT or
ray://HOST:PORT it connects there, after checking that the address answers at all (ray.init
itself retried an unreachable address for a minute)."""

from __future__ import annotations

import contextlib
import ipaddress
import os
import socket
import threading
from typing import Any

from gasswarm.experiments.executors.base import Executor, ExecutorError, Listener, Task, TaskCounts, failed

MAX_RETRIES = 3  # attempts after the first, per task, for a worker that died (not for a task's own error)
REACH_TIMEOUT_S = 5.0
CONNECT_TIMEOUT_S = 30.0  # ray.init to a cluster; a port that answers but is no Ray's hung it for ever
POLL_S = 0.2
INSTALL_HINT = "pip install 'gasswarm[cluster]'"
SINGLE_MACHINE_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"  # "0": Ray's single-machine mode, on 127.0.0.1


def import_ray():
    """ray, or ExecutorError saying how to install it."""
    try:
        import ray
    except ImportError as e:
        raise ExecutorError(f"--cluster ray needs Ray, which is not installed: {INSTALL_HINT}") from e
    return ray


@contextlib.contextmanager
def single_machine(on: bool):
    """While Ray starts or joins a Ray of this machine: its single-machine mode, in which it binds
    127.0.0.1 (the processes it starts inherit it; this process gets its old setting back)."""
    if not on:
        yield
        return
    import ray._private.ray_constants as constants

    old_env, old_flag = os.environ.get(SINGLE_MACHINE_ENV), constants.ENABLE_RAY_CLUSTER
    os.environ[SINGLE_MACHINE_ENV] = "0"
    constants.ENABLE_RAY_CLUSTER = False  # read from the module when Ray resolves addresses
    try:
        yield
    finally:
        constants.ENABLE_RAY_CLUSTER = old_flag
        if old_env is None:
            os.environ.pop(SINGLE_MACHINE_ENV, None)
        else:
            os.environ[SINGLE_MACHINE_ENV] = old_env


def host_port(address: str) -> tuple[str, int]:
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ExecutorError(f"--ray-address {address!r}: expected auto, HOST:PORT or ray://HOST:PORT")
    return host.strip("[]"), int(port)


def on_this_machine(address: str | None) -> bool:
    """No address (a Ray started here) or a loopback one: a Ray of this machine only. (Ray
    otherwise swaps 127.0.0.1 for the node's outward address, where nothing listens, and retries
    that for ever.)"""
    if address is None:
        return True
    if address == "auto":
        return False
    host, _ = host_port(address)
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


def check_reachable(address: str, timeout_s: float = REACH_TIMEOUT_S) -> None:
    """A TCP connection to HOST:PORT (ray:// or not) within timeout_s, else ExecutorError."""
    host, port = host_port(address)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as e:
        raise ExecutorError(f"cannot reach the Ray cluster at {address} ({e.strerror or e}): is `ray start --head` "
                            "running there, and is the port open to this machine?") from e


class _Attempts:
    """Each task's attempts and the worker process of the latest: an actor (Ray does not tell a
    driver that it retried a task)."""

    def __init__(self) -> None:
        self.seen: dict[int, tuple[int, int]] = {}

    def started(self, index: int, pid: int) -> int:
        attempts = self.seen.get(index, (0, 0))[0] + 1
        self.seen[index] = (attempts, pid)
        return attempts

    def snapshot(self) -> dict[int, tuple[int, int]]:
        return dict(self.seen)


def _run(tracker, index: int, fn, args: tuple):
    import ray

    try:
        ray.get(tracker.started.remote(index, os.getpid()), timeout=REACH_TIMEOUT_S)
    except Exception:  # noqa: BLE001 - the bookkeeping lost (its node gone) must not fail the task
        pass
    return fn(*args)


class RayExecutor(Executor):
    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        super().__init__()
        self.address = address
        ray = self.ray = import_ray()
        if address not in (None, "auto"):
            check_reachable(address)
        self._owns = not ray.is_initialized()
        if not self._owns:  # this process already has a Ray (a test's, a notebook's): that one, or none
            joined = ray.get_runtime_context().gcs_address
            if address not in (None, "auto", joined):
                raise ExecutorError(f"this process is already connected to the Ray cluster at {joined}; it cannot "
                                    f"join the one at {address} as well")
        else:
            with single_machine(on_this_machine(address)):
                if address is None:
                    ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, logging_level="warning")
                else:
                    self._connect(address)
        self._cpus = int(ray.cluster_resources().get("CPU", 0))  # when it joined (a cluster may grow)
        self._remote = ray.remote(max_retries=MAX_RETRIES, num_cpus=1)(_run)
        self._tracker_cls = ray.remote(num_cpus=0, max_restarts=-1)(_Attempts)
        self.pids: dict[int, int] = {}  # task index -> the worker process of its latest attempt (this map)

    def _connect(self, address: str) -> None:
        """ray.init(address) within CONNECT_TIMEOUT_S, else ExecutorError naming the address."""
        ray, outcome, timeout_s = self.ray, {}, CONNECT_TIMEOUT_S

        def connect() -> None:
            try:
                ray.init(address=address, log_to_driver=False, logging_level="warning")
                outcome["ok"] = True
            except Exception as e:  # ConnectionError: no cluster at 'auto'; others from the client
                outcome["error"] = e

        worker = threading.Thread(target=connect, name="ray-connect", daemon=True)
        worker.start()
        worker.join(timeout_s)
        where = "on this machine (--ray-address auto)" if address == "auto" else f"at {address}"
        if "ok" not in outcome:
            why = outcome.get("error") or f"no answer within {timeout_s:g} s (is that port a Ray head's?)"
            raise ExecutorError(f"cannot connect to a Ray cluster {where}: {why}. Start one with `ray start "
                                "--head`, or leave --ray-address out for a Ray on this machine")

    @property
    def workers(self) -> int:
        return self._cpus

    def _map(self, tasks: list[Task], listener: Listener) -> list[Any]:
        ray = self.ray
        # on the driver's node: it goes when the driver goes, not with a worker node that is lost
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        here = NodeAffinitySchedulingStrategy(ray.get_runtime_context().get_node_id(), soft=False)
        tracker = self._tracker_cls.options(scheduling_strategy=here).remote()
        refs = {self._remote.remote(tracker, i, t.fn, t.args): i for i, t in enumerate(tasks)}
        results: list[Any] = [None] * len(tasks)
        retried, seen = 0, {}
        try:
            while refs:
                # everything that is ready within POLL_S (one at a time cost a poll each: 12 ms a task)
                ready, _ = ray.wait(list(refs), num_returns=len(refs), timeout=POLL_S)
                for ref in ready:
                    i = refs.pop(ref)
                    try:
                        results[i] = ray.get(ref)
                    except ray.exceptions.RayTaskError as e:  # the task's own error: the cause is it
                        cause = e.cause if e.cause is not None else e
                        raise failed(tasks[i], cause) from cause  # cli's install hints read the cause
                    except ray.exceptions.RayError as e:  # its worker died MAX_RETRIES + 1 times
                        raise failed(tasks[i], e) from e
                try:
                    seen = ray.get(tracker.snapshot.remote(), timeout=REACH_TIMEOUT_S)
                except Exception:  # noqa: BLE001 - counts from the last snapshot rather than no result
                    pass
                retried = sum(a - 1 for a, _ in seen.values())
                self.pids = {i: pid for i, (_, pid) in seen.items()}
                running = sum(1 for i in refs.values() if i in seen)
                listener(TaskCounts(len(tasks), len(tasks) - len(refs), running, retried))
        finally:
            for ref in refs:
                ray.cancel(ref, force=True)
            ray.kill(tracker)
            self.retried += retried
        return results

    def summary(self) -> dict:
        return super().summary() | {"address": self.address or "local"}

    def close(self) -> None:
        if self._owns and self.ray.is_initialized():
            self.ray.shutdown()

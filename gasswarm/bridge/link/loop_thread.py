"""LoopThread: an asyncio event loop on a thread of its own, for callbacks from many vehicles.

The swarm runner uses two: one for every link's I/O (MavlinkVehicle: sockets read as data
arrives, heartbeats, TIMESYNC, setpoint streams) and one for every vehicle's control loop.
A reader, a writer and a control thread per vehicle meant, at 50 vehicles, 150 threads waking
~2,000 times a second under one GIL: the switching cost most of a core and queued every
decision behind it (sensor-to-setpoint p99 100-225 ms, bench/swarm_load.py). Two loops keep
the decisions apart from the I/O: a controller that hangs stalls the decisions, while the
links go on streaming, and after `command_max_age_s` stream zero velocity (the vehicles hover).

Callbacks must not block: anything that can (a TCP reconnect, PX4's OFFBOARD warm-up) runs on
a thread of its own. A callback's exception is reported through `log` and the loop goes on.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import threading
from typing import Any, Callable, Coroutine

CALL_TIMEOUT_S = 5.0  # wall seconds: a loop that does not answer in this time is wedged


class LoopError(RuntimeError):
    pass


class LoopThread:
    def __init__(self, name: str, log: Callable[[str], None] = print) -> None:
        self.name, self.log = name, log
        self.loop = asyncio.new_event_loop()
        self.loop.set_exception_handler(self._on_exception)
        self._thread = threading.Thread(target=self._run, name=f"{name}-loop", daemon=True)
        self._closed = False
        self._thread.start()

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        self.loop.run_forever()

    def _on_exception(self, loop, context: dict) -> None:
        exc = context.get("exception")
        self.log(f"{self.name} loop: {context.get('message', 'error')}"
                 + (f": {type(exc).__name__}: {exc}" if exc else ""))

    @property
    def in_loop(self) -> bool:
        return threading.current_thread() is self._thread

    # ------------------------------------------------------------------ from any thread
    def call_soon(self, fn: Callable, *args: Any) -> None:
        """Run fn(*args) on the loop's thread, soon; returns at once. Dropped once closed."""
        if not self._closed:
            try:
                self.loop.call_soon_threadsafe(fn, *args)
            except RuntimeError:  # closed meanwhile
                pass

    def call(self, fn: Callable, *args: Any, timeout_s: float = CALL_TIMEOUT_S) -> Any:
        """Run fn(*args) on the loop's thread and return its result (raises what it raised)."""
        if self.in_loop:
            return fn(*args)

        async def run() -> Any:
            return fn(*args)

        return self.run(run(), timeout_s)

    def submit(self, coro: Coroutine) -> concurrent.futures.Future:
        """Start a coroutine on the loop; its future (cancel() cancels it at its next await)."""
        if self._closed or self.in_loop:  # on its own thread a wait for it would wait for itself
            coro.close()
            raise LoopError(f"{self.name} loop is closed" if self._closed else
                            f"{self.name} loop: a coroutine submitted from the loop's own thread")
        return asyncio.run_coroutine_threadsafe(coro, self.loop)

    def run(self, coro: Coroutine, timeout_s: float | None = None) -> Any:
        """Run a coroutine on the loop and wait (bounded by timeout_s, wall seconds, if given)
        for its result; raises what it raised."""
        future = self.submit(coro)
        try:
            return future.result(timeout_s)
        except concurrent.futures.TimeoutError:
            future.cancel()
            raise LoopError(f"{self.name} loop did not answer within {timeout_s:g} s") from None

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(timeout=CALL_TIMEOUT_S)
        if not self._thread.is_alive():
            self.loop.close()

    # ------------------------------------------------------------------ on the loop's thread
    def call_later(self, delay_wall_s: float, fn: Callable, *args: Any) -> asyncio.TimerHandle:
        return self.loop.call_later(max(delay_wall_s, 0.0), fn, *args)

    def add_reader(self, fd: int, fn: Callable[[], None]) -> None:
        self.loop.add_reader(fd, fn)

    def remove_reader(self, fd: int) -> None:
        try:
            self.loop.remove_reader(fd)
        except (ValueError, OSError):  # already closed: nothing left to watch
            pass

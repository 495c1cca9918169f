"""CanSensorArray: a gas-sensor array read over CAN, behind the same SensorArray interface as the
simulated one.

Any python-can interface (socketcan, pcan, slcan, kvaser, virtual, udp_multicast, ...) opened
the python-can way from the config's `bus:` mapping. A reader thread decodes every frame with
the DBC (GasArrayProtocol), validates it (SensorValidator) and keeps the latest reading of each
sensor; `read()` assembles them into a SensorFrame with per-sensor validity and age. A bus that
fails is reopened with a bounded backoff while the sensors go stale, so the controller holds.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

import can
import numpy as np

from gasswarm.can.protocol import GasArrayProtocol, Measurement
from gasswarm.can.sensor_spec import CanSensorSpec
from gasswarm.can.validation import DEFAULT_STALE_S, SensorValidator, Snapshot
from gasswarm.sensors.sensor_array import SensorArray
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.core.clock import ScaledClock


class CanSensorArray(SensorArray):
    supports_frame_events = True

    def __init__(self, bus_kwargs: dict, protocol: GasArrayProtocol, sensors: list[CanSensorSpec],
                 clock: ScaledClock, stale_s: float = DEFAULT_STALE_S, stuck_s: float | None = None,
                 board_timeout_s: float | None = 3.0, recorder: can.Listener | None = None,
                 log: Callable[[str], None] = print, name: str = "can", bus: can.BusABC | None = None) -> None:
        self.specs = list(sensors)
        self._gain = np.array([s.gain for s in self.specs])
        self._offset = np.array([s.offset for s in self.specs])
        super().__init__(SensorGeometry([s.position_body_m for s in self.specs]),
                         calibration=lambda raw: self._gain * raw + self._offset)
        self.bus_kwargs, self.protocol, self.clock = dict(bus_kwargs), protocol, clock
        self.validator = SensorValidator([s.index for s in self.specs], [s.raw_min for s in self.specs],
                                         [s.raw_max for s in self.specs], stale_s, stuck_s, board_timeout_s)
        self.recorder, self.log, self.name = recorder, log, name
        self.last_snapshot: Snapshot | None = None
        self._lock = threading.Lock()
        self._new_frame = threading.Event()
        self._frame_listeners: list[Callable[[], None]] = []
        self._closed = threading.Event()
        self._reasons: tuple[str, ...] = ("",) * len(self.specs)
        self._complete: Snapshot | None = None
        self.complete_wall_s = 0.0
        self._bus = bus if bus is not None else self._open_bus()
        self._thread = threading.Thread(target=self._read_loop, name=f"{name}-can", daemon=True)
        self._thread.start()

    def _open_bus(self) -> can.BusABC:
        try:
            return can.Bus(**self.bus_kwargs)
        except (can.CanError, OSError, ValueError, ImportError) as e:
            raise can.CanInitializationError(f"{self.name}: cannot open CAN bus {self.bus_kwargs}: {e}") from None

    # ------------------------------------------------------------------ reader
    def _read_loop(self) -> None:
        backoff = 0.1
        while not self._closed.is_set():
            try:
                msg = self._bus.recv(timeout=0.05)
            except (can.CanError, OSError, ValueError) as e:
                with self._lock:
                    self.validator.on_bus_error()
                self.log(f"{self.name}: CAN bus error: {e}; reopening in {backoff:.1f} s")
                self._reopen(backoff)
                backoff = min(backoff * 2, 2.0)
                continue
            backoff = 0.1
            if msg is None:
                continue
            decoded = self.protocol.decode(msg)
            with self._lock:
                self.validator.on_decoded(self.clock.now(), decoded)
                if isinstance(decoded, Measurement):
                    k = self.validator.slot.get(decoded.sensor_index)
                    if k is not None and self._ends_cycle(k):
                        # keep the frame as it was when its last reading arrived: a reader
                        # that comes a little later still gets one coherent board cycle
                        self._complete = self.validator.snapshot(self.clock.now())
                        self.complete_wall_s = time.perf_counter()  # for latency measurements
                        self._new_frame.set()
                        self._tell_listeners()
            if self.recorder is not None:
                self.recorder.on_message_received(msg)

    def _ends_cycle(self, k: int) -> bool:
        """A board sends its sensors in ascending index order each cycle (see README): a reading
        from the highest-index sensor still reporting completes the frame."""
        now = self.clock.now()
        fresh = [self.specs[j].index for j, ch in enumerate(self.validator.channels)
                 if now - ch.time_s <= self.validator.stale_s]
        return self.specs[k].index >= max(fresh, default=-1)

    def _reopen(self, delay_s: float) -> None:
        try:
            self._bus.shutdown()
        except Exception:  # noqa: BLE001 - the bus is already broken
            pass
        self._closed.wait(delay_s)
        if self._closed.is_set():
            return
        try:
            self._bus = self._open_bus()
            self.log(f"{self.name}: CAN bus reopened")
        except can.CanInitializationError as e:
            self.log(str(e))
            self._bus = _DeadBus()

    # ------------------------------------------------------------------ SensorArray
    def wait_new_frame(self, timeout_s: float) -> bool:
        if self.clock.wait(self._new_frame, timeout_s):
            self._new_frame.clear()
            return True
        return False

    def add_frame_listener(self, fn: Callable[[], None]) -> None:
        self._frame_listeners.append(fn)

    def _tell_listeners(self) -> None:
        for fn in self._frame_listeners:
            try:
                fn()
            except Exception as e:  # noqa: BLE001 - a listener's failure must not stop the reading
                self.log(f"{self.name}: frame listener failed: {type(e).__name__}: {e}")

    def _sample(self, state: VehicleState, time_s: float):
        """The last complete board cycle, with validity and ages as of now (a sensor that has
        gone silent since is invalid)."""
        with self._lock:
            live, frame = self.validator.snapshot(self.clock.now()), self._complete
        snap = live if frame is None else Snapshot(
            frame.raw, frame.valid & live.valid, live.age_s, live.rate_hz,
            tuple(now or then for now, then in zip(live.reasons, frame.reasons)), live.counters, frame.sequences)
        self.last_snapshot = snap
        self._report_changes(snap.reasons)
        values = self._gain * snap.raw + self._offset
        dist = np.array([s.eq2.distance(v) if s.eq2 is not None else np.nan for s, v in zip(self.specs, values)])
        return snap.raw, snap.valid, {"age_s": np.minimum(snap.age_s, 1e9), "distance_m": dist}

    def _report_changes(self, reasons: tuple[str, ...]) -> None:
        for spec, old, new in zip(self.specs, self._reasons, reasons):
            if bool(old) != bool(new) or (new and old.split(" (")[0] != new.split(" (")[0]):
                self.log(f"{self.name}: sensor {spec.index} " + (f"invalid: {new}" if new else "valid again"))
        self._reasons = reasons

    @property
    def counters(self) -> dict:
        with self._lock:
            return dict(self.validator.counters)

    def close(self) -> None:
        self._closed.set()
        self._thread.join(timeout=2)
        try:
            self._bus.shutdown()
        except Exception:  # noqa: BLE001
            pass
        if self.recorder is not None:
            self.recorder.stop()


class _DeadBus:
    """Stands in for a bus that could not be reopened: every recv fails, so the reader retries."""

    def recv(self, timeout=None):
        raise can.CanOperationError("bus not available")

    def shutdown(self) -> None:
        pass

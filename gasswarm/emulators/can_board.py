"""EmulatedGasBoard: a gas-sensor board in software, speaking the DBC protocol on a real
python-can bus, so plume -> CAN frames -> bridge -> MAVLink -> autopilot runs with no hardware.

It samples a plume at each sensor's position on a moving vehicle (pose from a callable, e.g. a
MAVLink link's telemetry), converts to raw counts with the sensor's inverse calibration, and
sends one GasMeasurement per sensor per cycle plus a 1 Hz GasBoardStatus. Rates are in vehicle
Hz on the shared speed-up clock. `drop` silences chosen sensors for a window (fault injection).
"""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass
from typing import Callable

import can
import numpy as np

from gasswarm.can.sensor_spec import CanSensorSpec
from gasswarm.can.protocol import BoardStatus, GasArrayProtocol, Measurement
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.core.clock import ScaledClock
from gasswarm.fields.plumes import PlumeModel


@dataclass(frozen=True)
class SensorDropout:
    """Sensors `indices` send nothing from `start_s` for `duration_s` (board time)."""

    indices: tuple[int, ...]
    start_s: float
    duration_s: float

    def silent(self, index: int, t_s: float) -> bool:
        return index in self.indices and self.start_s <= t_s < self.start_s + self.duration_s


class EmulatedGasBoard:
    def __init__(self, bus: can.BusABC, protocol: GasArrayProtocol, sensors: list[CanSensorSpec],
                 plume: PlumeModel, pose: Callable[[], VehicleState | None], clock: ScaledClock,
                 rate_hz: float = 50.0, noise_sigma: float = 0.0, rng: np.random.Generator | None = None,
                 dropouts: tuple[SensorDropout, ...] = (), faulty: frozenset[int] = frozenset()) -> None:
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self.bus, self.protocol, self.specs = bus, protocol, list(sensors)
        self.positions = np.array([s.position_body_m for s in self.specs], dtype=float)
        self.plume, self.pose, self.clock = plume, pose, clock
        self.period_s = 1.0 / rate_hz
        self.noise_sigma = noise_sigma
        self.rng = rng if rng is not None else np.random.default_rng()
        self.dropouts = tuple(dropouts)
        self.faulty = frozenset(faulty)  # sensor indices whose readings carry the fault flag
        self.sequence = np.zeros(len(self.specs), dtype=int)
        self.status_sequence = 0
        self.sent = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = clock.now()

    def cycle(self) -> int:
        """Send one reading of every sensor (those not silenced); returns frames sent."""
        state = self.pose()
        if state is None:
            return 0
        values = self.plume.sample_on_vehicle(self.positions, state.pos_ne_m, state.yaw_rad, state.alt_rel_m,
                                              self.clock.now())
        if self.noise_sigma > 0:
            values = values + self.rng.normal(0.0, self.noise_sigma, size=values.shape)
        t = self.clock.now() - self._t0
        sent = 0
        for k, spec in enumerate(self.specs):
            if any(d.silent(spec.index, t) for d in self.dropouts):
                continue
            raw = int(spec.raw_for(values[k]))
            self.sequence[k] = (self.sequence[k] + 1) % 256
            msg = self.protocol.encode_measurement(
                Measurement(spec.index, raw, int(self.sequence[k]), spec.index in self.faulty, raw >= 65535,
                            False, False))
            self.bus.send(msg)
            sent += 1
        self.sent += sent
        return sent

    def send_status(self) -> None:
        self.status_sequence = (self.status_sequence + 1) % 256
        uptime = int(self.clock.now() - self._t0) & 0xFFFF
        self.bus.send(self.protocol.encode_status(
            BoardStatus(self.protocol.node_id, "RUN", len(self.specs), uptime, 5.0, self.status_sequence)))

    def run(self) -> None:
        """Send until stop(); blocking. A bus error is reported once and the board goes on, as
        a real board on a flaky bus would."""
        next_cycle = next_status = self.clock.now()
        failing = False
        while not self._stop.is_set():
            now = self.clock.now()
            try:
                if now >= next_status:
                    next_status += 1.0
                    self.send_status()
                if now >= next_cycle:
                    next_cycle = max(next_cycle + self.period_s, now)
                    self.cycle()
                failing = False
            except can.CanError as e:
                if self._stop.is_set():
                    return
                if not failing:
                    print(f"board {self.protocol.node_id}: CAN send failed: {e}", file=sys.stderr, flush=True)
                failing = True
            self._stop.wait(self.clock.wall(max(min(next_cycle, next_status) - self.clock.now(), 0.0)))

    def start(self) -> "EmulatedGasBoard":
        self._thread = threading.Thread(target=self.run, name=f"board-{self.protocol.node_id}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop sending and wait (bounded) for the last frame to go, so the bus can be shut down."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

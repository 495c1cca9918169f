"""The gas-sensor array's CAN protocol, described in gasswarm/configs/gas_sensor_array.dbc and coded by
cantools (no hand-written bit twiddling).

Two messages, each at `base id + node id` (11-bit ids, like CANopen's function code + node):
- GasMeasurement (default base 0x300), 6 bytes: sensor index, 16-bit raw reading, per-sensor
  rolling sequence counter, status flags (fault, saturated, warm-up, heater off).
- GasBoardStatus (default base 0x700), 8 bytes, 1 Hz heartbeat: node id, board state, sensor
  count, uptime, supply voltage, sequence.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import can
import cantools

DEFAULT_DBC = Path(__file__).resolve().parents[1] / "configs" / "gas_sensor_array.dbc"  # package data
MEASUREMENT, STATUS = "GasMeasurement", "GasBoardStatus"
BOARD_STATES = ("BOOT", "WARMUP", "RUN", "FAULT")


@dataclass(frozen=True)
class Measurement:
    sensor_index: int
    raw: int
    sequence: int
    fault: bool
    saturated: bool
    warmup: bool
    heater_off: bool


@dataclass(frozen=True)
class BoardStatus:
    node_id: int
    state: str
    sensor_count: int
    uptime_s: int
    supply_v: float
    sequence: int


@dataclass(frozen=True)
class Rejected:
    """A frame with one of our ids that cannot be used; `reason` is a validation counter name."""

    reason: str  # 'bad_dlc', 'undecodable', 'error_frame', 'remote_frame'
    detail: str = ""


class GasArrayProtocol:
    def __init__(self, dbc_path: str | Path = DEFAULT_DBC, node_id: int = 1,
                 measurement_base_id: int = 0x300, status_base_id: int = 0x700) -> None:
        if not 0 <= node_id <= 0x7F:
            raise ValueError(f"node_id must be 0..127, got {node_id}")
        self.db = cantools.database.load_file(str(dbc_path))
        self.measurement = self.db.get_message_by_name(MEASUREMENT)
        self.status = self.db.get_message_by_name(STATUS)
        self.node_id = node_id
        self.measurement_id = measurement_base_id + node_id
        self.status_id = status_base_id + node_id
        if max(self.measurement_id, self.status_id) > 0x7FF:
            raise ValueError(f"CAN ids {self.measurement_id:#x}/{self.status_id:#x} do not fit 11 bits")

    # ------------------------------------------------------------------ board side
    def encode_measurement(self, m: Measurement, timestamp: float = 0.0) -> can.Message:
        data = self.measurement.encode({"SensorIndex": m.sensor_index, "RawReading": m.raw, "Sequence": m.sequence,
                                        "Fault": int(m.fault), "Saturated": int(m.saturated),
                                        "Warmup": int(m.warmup), "HeaterOff": int(m.heater_off), "Reserved": 0})
        return can.Message(arbitration_id=self.measurement_id, data=data, is_extended_id=False, timestamp=timestamp)

    def encode_status(self, s: BoardStatus, timestamp: float = 0.0) -> can.Message:
        data = self.status.encode({"NodeId": s.node_id, "BoardState": s.state, "SensorCount": s.sensor_count,
                                   "Uptime": s.uptime_s, "SupplyVoltage": s.supply_v, "Sequence": s.sequence})
        return can.Message(arbitration_id=self.status_id, data=data, is_extended_id=False, timestamp=timestamp)

    # ------------------------------------------------------------------ bridge side
    def decode(self, msg: can.Message) -> Measurement | BoardStatus | Rejected | None:
        """None for a frame that is not ours (another id); Rejected for ours but unusable."""
        if msg.is_error_frame:
            return Rejected("error_frame")
        if msg.is_extended_id or msg.arbitration_id not in (self.measurement_id, self.status_id):
            return None
        if msg.is_remote_frame:
            return Rejected("remote_frame")
        spec = self.measurement if msg.arbitration_id == self.measurement_id else self.status
        if len(msg.data) != spec.length:
            return Rejected("bad_dlc", f"{spec.name} with {len(msg.data)} bytes, expected {spec.length}")
        try:
            f = spec.decode(bytes(msg.data), decode_choices=True)
        except (cantools.database.DecodeError, ValueError, KeyError) as e:
            return Rejected("undecodable", str(e))
        if spec is self.measurement:
            return Measurement(int(f["SensorIndex"]), int(f["RawReading"]), int(f["Sequence"]), bool(f["Fault"]),
                               bool(f["Saturated"]), bool(f["Warmup"]), bool(f["HeaterOff"]))
        state = f["BoardState"]
        state = str(state) if not isinstance(state, int) else (BOARD_STATES[state] if state < 4 else f"STATE({state})")
        return BoardStatus(int(f["NodeId"]), state, int(f["SensorCount"]), int(f["Uptime"]),
                           float(f["SupplyVoltage"]), int(f["Sequence"]))

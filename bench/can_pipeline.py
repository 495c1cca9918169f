"""CAN sensor pipeline figures, measured on this machine in one run:

1. decode + validate throughput: GasMeasurement frames through GasArrayProtocol.decode (cantools)
   and SensorValidator, one process, no bus (target >= 20,000 frames/s);
2. frame-to-setpoint latency: an emulated 6-sensor board at 50 Hz on a python-can virtual bus,
   CanSensorArray, the vector-sum controller triggered by each complete frame, and MavlinkVehicle
   sending SET_POSITION_TARGET_LOCAL_NED to the mock autopilot over loopback TCP. Latency is from
   the arrival of the frame's last reading at the bridge to the setpoint leaving the socket
   (target p99 <= 5 ms).

Run: `python bench/can_pipeline.py [--seconds 20]`.
"""

from __future__ import annotations

import argparse
import random
import time

import can
import numpy as np

from gasswarm.sensors.can_array import CanSensorArray
from gasswarm.can.sensor_spec import CanSensorSpec
from gasswarm.can.protocol import GasArrayProtocol, Measurement
from gasswarm.can.validation import SensorValidator
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.core.clock import ScaledClock
from gasswarm.controllers.vector_sum import VectorSumController
from gasswarm.emulators.can_board import EmulatedGasBoard
from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN, MockAutopilot
from gasswarm.autopilots.mock.options import MockOptions
from gasswarm.fields.plumes import GaussianPlume

RING = [(0.25 * np.cos(a), 0.25 * np.sin(a)) for a in np.arange(6) * np.pi / 3]
SPECS = [CanSensorSpec(i, p, gain=0.01) for i, p in enumerate(RING)]


def decode_throughput(frames: int = 60_000) -> float:
    proto = GasArrayProtocol(node_id=1)
    msgs = [proto.encode_measurement(Measurement(i % 6, 1000 + i % 500, (i // 6 + 1) % 256, False, False, False, False))
            for i in range(frames)]
    validator = SensorValidator(list(range(6)), [1] * 6, [65534] * 6, stale_s=1.0)
    t0 = time.perf_counter()
    for k, msg in enumerate(msgs):
        validator.on_decoded(k * 1e-4, proto.decode(msg))
    elapsed = time.perf_counter() - t0
    assert validator.counters["measurements"] == frames and validator.counters["sequence_gap"] == 0
    return frames / elapsed


def latency(seconds: float) -> np.ndarray:
    clock = ScaledClock(1.0)
    port = random.randrange(30000, 40000)
    mock = MockAutopilot(1, MockOptions(transport="tcp", base_port=port, ekf_ready_s=0.5)).start()
    link = MavlinkVehicle("bench", mock.ports[0].connection, 1, DEFAULT_ORIGIN, clock, log=lambda m: None)
    channel = f"bench-{random.random()}"
    board_bus = can.Bus(interface="virtual", channel=channel)
    array = CanSensorArray({"interface": "virtual", "channel": channel}, GasArrayProtocol(node_id=1), SPECS, clock,
                           board_timeout_s=None)
    try:
        link.connect()
        link.prepare_flight(5.0)
        pose = VehicleState(0.0, np.array([0.0, 20.0, -5.0]), np.zeros(3), 5.0, 0.0, True, "GUIDED")
        board = EmulatedGasBoard(board_bus, GasArrayProtocol(node_id=1), SPECS, GaussianPlume(), lambda: pose, clock,
                                 rate_hz=50.0).start()
        ctl = VectorSumController(array.geometry)
        out = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if not array.wait_new_frame(0.5):
                continue
            t_frame = array.complete_wall_s
            sent_before = link.counters.setpoints_sent
            cmd = ctl.decide(array.read(pose, clock.now()), pose)
            link.command_velocity(np.array([*cmd.vel_ne_mps, 0.0]) * 0.0, send_now=True)  # hover: the bench is static
            deadline = time.perf_counter() + 0.1
            while link.counters.setpoints_sent == sent_before and time.perf_counter() < deadline:
                time.sleep(0.0001)
            out.append(link.last_setpoint_wall_s - t_frame)
        board.stop()
        return np.array(out)
    finally:
        array.close()
        board_bus.shutdown()
        link.close()
        mock.stop()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0)
    args = p.parse_args()
    rate = decode_throughput()
    print(f"decode + validate: {rate:,.0f} frames/s (target >= 20,000: {rate / 20_000:.1f}x)")
    lat = latency(args.seconds) * 1e3
    p50, p99, worst = np.percentile(lat, 50), np.percentile(lat, 99), lat.max()
    print(f"frame-to-setpoint latency over {len(lat)} frames (6 sensors x 50 Hz): "
          f"p50 {p50:.2f} ms, p99 {p99:.2f} ms, max {worst:.2f} ms (target p99 <= 5 ms)")


if __name__ == "__main__":
    main()

import threading

import can
import numpy as np

from gasswarm.can.sensor_spec import CanSensorSpec
from gasswarm.can.protocol import GasArrayProtocol
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.core.clock import ScaledClock
from gasswarm.emulators.can_board import EmulatedGasBoard
from gasswarm.fields.plumes import GaussianPlume

SPECS = [CanSensorSpec(i, (0.25 * np.cos(a), 0.25 * np.sin(a)), gain=0.01) for i, a in enumerate(np.arange(6))]


class FlakyBus(can.BusABC):
    """Fails the first `failures` sends, then takes everything."""

    def __init__(self, failures: int) -> None:
        super().__init__(channel="flaky")
        self.failures, self.sent, self.lock = failures, 0, threading.Lock()

    def send(self, msg, timeout=None):
        with self.lock:
            if self.failures:
                self.failures -= 1
                raise can.CanOperationError("no buffer space")
            self.sent += 1

    def _recv_internal(self, timeout):
        return None, False


def test_board_reports_a_failing_bus_once_and_goes_on(capsys):
    bus = FlakyBus(failures=20)
    pose = lambda: VehicleState(0.0, np.array([0.0, 20.0, -5.0]), np.zeros(3), 5.0, 0.0, True, "GUIDED")  # noqa: E731
    board = EmulatedGasBoard(bus, GasArrayProtocol(node_id=3), SPECS, GaussianPlume(), pose, ScaledClock(10.0),
                             rate_hz=50).start()
    try:
        deadline = threading.Event()
        for _ in range(100):
            if bus.sent >= 30:
                break
            deadline.wait(0.02)
    finally:
        board.stop()
    assert bus.sent >= 30 and not board._thread.is_alive()
    assert capsys.readouterr().err.count("board 3: CAN send failed: no buffer space") == 1

"""The Controller interface: one object per vehicle, pure (no I/O), used by sim and bridge alike."""

from __future__ import annotations

from abc import ABC, abstractmethod

from gasswarm.core.sensor_frame import SensorFrame
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.core.command import Command


class Controller(ABC):
    """Turns the vehicle's own sensor frame and state into a Command. Holds per-vehicle memory
    (e.g. a stopping rule's history) but does no I/O, so it runs unchanged in simulation."""

    @abstractmethod
    def decide(self, frame: SensorFrame, state: VehicleState) -> Command: ...

    def reset(self) -> None:
        """Forget per-flight memory."""

    def senses(self, frame: SensorFrame, state: VehicleState) -> bool:
        """Whether this frame is one the controller can steer by (enough valid sensors, a
        heading): the stopping rule reads only such frames, so a degraded array holds instead
        of ending its search on a reading it cannot follow."""
        return True

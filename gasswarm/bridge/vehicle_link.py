"""VehicleLink: the hardware boundary to one autopilot, and the errors it raises.

The swarm runner only talks to this interface. `MavlinkVehicle` (pymavlink) is the backend for
ArduPilot and PX4, real, SITL or the mock autopilot alike: the mock is a MAVLink peer on a
socket, so the link cannot tell it from SITL.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from gasswarm.core.vehicle_state import VehicleState


class LinkError(RuntimeError):
    """A vehicle did not do what it was asked; the message names the vehicle and the reason."""


class CommandRefused(LinkError):
    def __init__(self, vehicle: str, command: str, result: str, reason: str = "") -> None:
        self.vehicle, self.command, self.result, self.reason = vehicle, command, result, reason
        text = f"{vehicle}: {command} refused with {result}"
        super().__init__(text + (f" ({reason})" if reason else ""))


class LinkTimeout(LinkError):
    pass


class VehicleLink(ABC):
    name: str

    @abstractmethod
    def connect(self) -> None:
        """Open the link and wait for the vehicle's heartbeat (bounded)."""

    @abstractmethod
    def state(self) -> VehicleState | None:
        """The latest telemetry, or None before the first position."""

    @abstractmethod
    def prepare_flight(self, altitude_m: float) -> None:
        """Wait for a position, arm, take off to `altitude_m` above home, and enter the mode that
        follows velocity setpoints, with the setpoint stream running."""

    @abstractmethod
    def command_velocity(self, vel_ned_mps: np.ndarray, send_now: bool = False) -> None:
        """Set the velocity the setpoint stream sends (local NED, m/s); send_now: don't wait for
        the stream's next period."""

    @abstractmethod
    def land(self, wait: bool = True) -> None:
        """Stop the setpoint stream and land where the vehicle is."""

    @abstractmethod
    def close(self) -> None: ...

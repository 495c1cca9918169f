"""VehicleLink: the hardware boundary to one autopilot, and the errors it raises.

The swarm runner only talks to this interface (it is typed on it). `MavlinkVehicle` (pymavlink) is the backend for
ArduPilot and PX4, real, SITL or the mock autopilot alike: the mock is a MAVLink peer on a
socket, so the link cannot tell it from SITL.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from typing import TYPE_CHECKING, Callable

from gasswarm.core.vehicle_state import VehicleState
from gasswarm.mavlink.flavours import Flavour, down_modes

if TYPE_CHECKING:
    from gasswarm.bridge.link.peers import PeerView


class LinkError(RuntimeError):
    """A vehicle did not do what it was asked; the message names the vehicle and the reason."""


class CommandRefused(LinkError):
    def __init__(self, vehicle: str, command: str, result: str, reason: str = "") -> None:
        self.vehicle, self.command, self.result, self.reason = vehicle, command, result, reason
        text = f"{vehicle}: {command} refused with {result}"
        super().__init__(text + (f" ({reason})" if reason else ""))


class LinkTimeout(LinkError):
    pass


class TakenOver(LinkError):
    """The vehicle is armed in a mode that is not the bridge's (flight_procedures.py: before it
    was asked, while it was asked, climbing, landing, or hovering at the source): a pilot's, a
    GCS's or its own failsafe's. It is theirs now: a hand-over, not a failure (no safe state is
    commanded over it). outcome: autopilot_failsafe (LAND, RTL) or mode_changed."""

    def __init__(self, vehicle: str, mode: str, doing: str, outcome: str) -> None:
        self.vehicle, self.mode, self.doing, self.outcome = vehicle, mode, doing, outcome
        super().__init__(f"{vehicle}: taken over in {mode} {doing}")

    @classmethod
    def of(cls, vehicle: str, flavour: Flavour, mode: str, doing: str) -> "TakenOver":
        failsafe = mode in down_modes(flavour)  # the autopilot's own way down
        return cls(vehicle, mode, doing, "autopilot_failsafe" if failsafe else "mode_changed")


class VehicleLink(ABC):
    """Every member the swarm runner uses, and nothing else: a second backend (MAVSDK, ROS 2)
    implements these. Times are vehicle seconds; positions and velocities local NED."""

    name: str
    sysid: int
    flavour: Flavour | None  # None until the first heartbeat names the autopilot
    counters: object  # what the link counted (messages, setpoints, rejects): .public() -> dict

    # ---------------------------------------------------------------- state
    @abstractmethod
    def state(self) -> VehicleState | None:
        """The latest telemetry, or None before the first position."""

    @property
    @abstractmethod
    def armed(self) -> bool: ...

    @property
    @abstractmethod
    def mode(self) -> str:
        """The autopilot's mode by name (GUIDED, OFFBOARD, HOLD, ...)."""

    @property
    @abstractmethod
    def seconds_since_heartbeat(self) -> float: ...

    @property
    @abstractmethod
    def seconds_since_position(self) -> float: ...

    @property
    @abstractmethod
    def latency_s(self) -> float:
        """One-way link latency (s): the age of a report when it arrives."""

    def peers(self) -> dict[int, "PeerView"]:
        """The scenario's other vehicles heard on this link (drones sharing one MAVLink network
        through a router): sysid -> PeerView (where it is, whether a bridge flies it, how far
        from there it may be once silent). None here; MavlinkVehicle keeps them."""
        return {}

    def peer_readings(self) -> dict[int, tuple[float, float]]:
        """The other vehicles' shared gas readings heard: sysid -> (level, when heard). None here."""
        return {}

    def share_reading(self, level: float) -> bytes | None:
        """Send this vehicle's gas level to the other drones; a link that cannot returns None."""
        return None

    def hear_shared(self, buf: bytes) -> None:
        """A reading another vehicle shared, handed over in-process; ignored here."""

    def announce_seek(self, outcome: str) -> None:
        """Tell the other drones how this vehicle's seek ended, if at the source; a link that
        cannot says nothing."""

    # ---------------------------------------------------------------- procedures
    @abstractmethod
    def connect(self) -> None:
        """Open the link and wait for the vehicle's heartbeat (bounded)."""

    @abstractmethod
    def request_streams(self, wait: bool = True) -> None:
        """Ask for the telemetry the bridge needs; wait=False: send and do not wait for ACKs."""

    @abstractmethod
    def prepare_flight(self, altitude_m: float, ready: Callable[[], None] | None = None) -> None:
        """Wait for a position, call `ready` (it raises LinkError to stop before arming), arm,
        take off to `altitude_m` above home, and enter the mode that follows velocity setpoints,
        with the setpoint stream running."""

    @abstractmethod
    def start_setpoints(self) -> None:
        """Start the setpoint stream at zero and enter the velocity-following mode."""

    @abstractmethod
    def stop_setpoints(self) -> None:
        """Stop streaming: the autopilot's own mode, or its pilot, has the vehicle."""

    @abstractmethod
    def command_velocity(self, vel_ned_mps: np.ndarray, send_now: bool = False,
                         input_wall_s: float | None = None) -> None:
        """Set the velocity the setpoint stream sends (local NED, m/s, over the ground); send_now:
        don't wait for the stream's next period; input_wall_s: when the decision's inputs were
        read (perf_counter), for the latency counter."""

    @abstractmethod
    def land(self, wait: bool = True) -> None:
        """Stop the setpoint stream and land where the vehicle is."""

    @abstractmethod
    def return_to_launch(self) -> None: ...

    @abstractmethod
    def wait_disarmed(self, timeout_s: float | None = None) -> None:
        """Wait (bounded) for the vehicle to land and disarm."""

    @abstractmethod
    def announce(self, text: str) -> None:
        """A text for the operator: a STATUSTEXT a GCS shows."""

    @abstractmethod
    def close(self) -> None: ...

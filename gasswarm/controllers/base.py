"""The Controller interface: one object per vehicle, pure (no I/O), used by sim and bridge alike.

The public contract of a controller, ours or a plugin's (docs/plugins.md; gasswarm.api
carries its version): built as `Cls(geometry, **params)`, asked `decide(frame, state)` once
per control tick, `reset()` before a flight. It sees its own vehicle's sensor frame and state,
and, if it declares `listens = True`, what the other vehicles share (`hear`). It must do no
I/O and return within a control period: the bridge runs every vehicle's decisions on one loop.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from gasswarm.core.sensor_frame import SensorFrame
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.core.command import Command


class Controller(ABC):
    """Turns the vehicle's own sensor frame and state into a Command. Holds per-vehicle memory
    (e.g. a stopping rule's history) but does no I/O, so it runs unchanged in simulation."""

    # True: the controller uses the others' shared readings, so the bridge shares this
    # vehicle's level (NAMED_VALUE_FLOAT "GAS") and feeds it theirs through hear()
    listens = False

    @abstractmethod
    def decide(self, frame: SensorFrame, state: VehicleState) -> Command:
        """The command for this tick. A search ends with `Command.stop(reason, done=True,
        outcome="source_found")` (or another outcome: "no_progress", ...)."""

    def reset(self) -> None:
        """Forget per-flight memory."""

    def hear(self, peer_id: int, pos_ne_m, value: float) -> None:
        """Another vehicle's shared reading (its sysid, its north-east position in m, its level):
        called between ticks, for a controller that listens."""

    def batch_key(self):
        """Controllers whose keys are equal and not None are decided together, in one call
        (controllers/decide_together.py; the class gives decide_group); None, the default: each alone."""
        return None

    def senses(self, frame: SensorFrame, state: VehicleState) -> bool:
        """Whether this frame is one the controller can steer by (enough valid sensors, a
        heading): the stopping rule reads only such frames, so a degraded array holds instead
        of ending its search on a reading it cannot follow."""
        return True

"""gasswarm's plugin contract: everything a controller or sensor-board plugin imports, and the
contract's version. docs/plugins.md is its page, with a complete worked example.

    from gasswarm.api import Command, Controller

    class MySeeker(Controller):
        api_version = 1                      # the contract it was written against
        class Params(pydantic.BaseModel):    # its parameters (optional): validated as ours are
            speed_mps: float = 1.0
        def __init__(self, geometry, speed_mps=1.0): ...
        def decide(self, frame, state) -> Command: ...

A controller is built as `Cls(geometry, **params)` (geometry: the vehicle's SensorGeometry),
reset() before a flight, and asked decide(frame, state) every control tick. A batch form,
decide_batch(obs) -> BatchCommand over E episodes x R robots, is optional: without it the
simulators fly one instance per robot. A sensor board is a SensorArray subclass, built as
`Cls(geometry, **params)`, that implements _sample(state, time_s).

The version counts breaking changes of this contract; a plugin that declares another
`api_version` is refused with an error naming both.
"""

from gasswarm.controllers.base import Controller
from gasswarm.controllers.batch_controller import BatchController, HitDetector, hits, sensing
from gasswarm.core.batch import BatchCommand, BatchObservation, SharedReadings
from gasswarm.core.command import Command
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.sensors.sensor_array import SensorArray

API_VERSION = 1

__all__ = ["API_VERSION", "BatchCommand", "BatchController", "BatchObservation", "Command", "Controller",
           "HitDetector", "SensorArray", "SensorFrame", "SensorGeometry", "SharedReadings", "VehicleState", "hits",
           "sensing"]

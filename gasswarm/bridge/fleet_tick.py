"""The fleet's tick: every vehicle on the control loop ticks at the same instants and has its
decision made with the others' in one call.

FleetTicks: vehicles flown on the timer wake together, a group of at most TICK_GROUP at a time,
in one turn of the control loop: the groups' ticks spread evenly over the control period on the
bridge clock (staggered, each on its own timer, they would come one or two to a turn and nothing
could be decided together; all at once, the last vehicle's setpoint would wait for every other
vehicle's: 120 ms at 100 vehicles, against 6 ms one at a time).
Ticks that came late, or a leg's first, may share a turn with another group's: all asked in one
turn are one batch.
FleetDecisions: the decisions asked in one turn of the loop, made in the next by
decide_together (controllers/decide_together.py): those alike in one batched computation. A
controller that is not batched is asked at once, as before.
"""

from __future__ import annotations

import asyncio
import math

from gasswarm.controllers.base import Controller
from gasswarm.controllers.decide_together import batch_key, decide_together
from gasswarm.core.clock import ScaledClock
from gasswarm.core.command import Command
from gasswarm.core.sensor_frame import SensorFrame
from gasswarm.core.vehicle_state import VehicleState


# vehicles ticked and decided together at most: a batch's cost per vehicle is near its least
# by then (vector-sum: ~90 us a vehicle at 10, ~50 at 100), and the sensor-to-setpoint latency
# stays that of a group's tick
TICK_GROUP = 10


class FleetTicks:
    def __init__(self, clock: ScaledClock, period_s: float) -> None:
        self.clock, self.period_s = clock, period_s
        self._ticks: dict[tuple[int, int, int], asyncio.Event] = {}  # (groups, group, tick) -> woken at it
        self._fired: dict[tuple[int, int], int] = {}  # (groups, group) -> its last tick that woke its vehicles

    @staticmethod
    def groups(vehicles: int) -> int:
        return max(1, math.ceil(vehicles / TICK_GROUP))

    async def next(self, group: int = 0, groups: int = 1) -> float:
        """Wait for group's next tick of `groups` spread over the period (never more than one
        period), one timer for all who wait for the same tick; returns its time (bridge clock s)."""
        which = (groups, group % groups)
        phase_s = self.period_s * which[1] / groups
        # after the tick that last woke the group: a timer may fire a hair before its time
        n = max(math.floor((self.clock.now() - phase_s) / self.period_s) + 1, self._fired.get(which, -1) + 1)
        at_s = n * self.period_s + phase_s
        key = (*which, n)
        event = self._ticks.get(key)
        if event is None:
            event = self._ticks[key] = asyncio.Event()
            delay_s = self.clock.wall(max(at_s - self.clock.now(), 0.0))
            asyncio.get_running_loop().call_later(delay_s, self._fire, key)
        await event.wait()
        return at_s

    def _fire(self, key: tuple[int, int, int]) -> None:
        self._fired[key[:2]] = max(self._fired.get(key[:2], -1), key[2])
        self._ticks.pop(key).set()


class FleetDecisions:
    def __init__(self) -> None:
        self._asked: list[tuple[Controller, SensorFrame, VehicleState, asyncio.Future]] = []

    async def decide(self, controller: Controller, frame: SensorFrame, state: VehicleState) -> Command:
        """controller.decide(frame, state), with the others asked in this turn of the loop."""
        if batch_key(controller) is None:
            return controller.decide(frame, state)
        loop = asyncio.get_running_loop()
        if not self._asked:
            loop.call_soon(self._decide_asked)
        future = loop.create_future()
        self._asked.append((controller, frame, state, future))
        return await future

    def _decide_asked(self) -> None:
        asked, self._asked = self._asked, []
        # a vehicle whose flight was cancelled while it waited is asked too: its controller's
        # memory moves on as it would have, and nobody takes the answer
        failed = "was interrupted"
        try:
            got = decide_together([a[0] for a in asked], [a[1] for a in asked], [a[2] for a in asked])
            for (_, _, _, future), cmd in zip(asked, got):
                if future.done():
                    continue
                try:
                    if isinstance(cmd, BaseException):
                        future.set_exception(cmd)
                    else:
                        future.set_result(cmd)
                except Exception:  # noqa: BLE001 - StopIteration cannot be a future's: the next one is answered too
                    future.set_exception(RuntimeError(f"the controller's decision raised {cmd!r}"))
        except Exception as e:  # noqa: BLE001 - outside any one controller: every vehicle asked hears it
            failed = f"failed: {e!r}"
        finally:  # whatever it was (an interrupt too): nobody is left waiting for ever
            for *_, future in asked:
                if not future.done():
                    future.set_exception(RuntimeError(f"deciding the fleet's turn {failed}"))

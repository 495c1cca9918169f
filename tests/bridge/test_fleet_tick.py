"""The fleet's tick (bridge/fleet_tick.py): vehicles of a group wake together at their group's
tick, the groups spread over the control period, and the decisions asked in one turn of the
control loop are made in one call, each answer (or error) its own vehicle's."""

import asyncio

import numpy as np
import pytest

from gasswarm.bridge.fleet_tick import TICK_GROUP, FleetDecisions, FleetTicks
from gasswarm.controllers.surge_cast import SurgeCastController
from gasswarm.controllers.vector_sum import VectorSumController
from gasswarm.core.clock import ScaledClock
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from tests.helpers import state_at, vector_sum_batches

RING = SensorGeometry.ring(6, 0.1)
PERIOD_S = 0.1


def frame(k: int, t_s: float = 1.0) -> SensorFrame:
    values = 100.0 + np.linspace(0.0, 3.0, 6) * (k + 1)
    return SensorFrame(t_s, values, values, np.ones(6, dtype=bool), RING)


def test_groups_of_at_most_tick_group_vehicles():
    assert FleetTicks.groups(1) == 1 and FleetTicks.groups(TICK_GROUP) == 1
    assert FleetTicks.groups(TICK_GROUP + 1) == 2 and FleetTicks.groups(250) == -(-250 // TICK_GROUP)


def test_a_group_wakes_together_at_its_tick_and_the_groups_spread_over_the_period():
    clock = ScaledClock(5.0)  # 5x: the period is 20 ms of wall time
    ticks = FleetTicks(clock, PERIOD_S)
    woke: list[tuple[int, float, float, float]] = []  # group, asked at, its tick, woken at

    async def vehicle(group: int):
        await ticks.next(group, 4)  # from a tick of its group on, its three ask in one turn
        for _ in range(3):
            asked = clock.now()
            tick = await ticks.next(group, 4)
            woke.append((group, asked, tick, clock.now()))

    async def main():
        await asyncio.gather(*(vehicle(k % 4) for k in range(12)))

    asyncio.run(main())
    assert len(woke) == 36
    for group, asked, tick, now in woke:
        # the next of its group's, a period on at most (the slack: the clock read before the call)
        assert asked < tick <= asked + 1.5 * PERIOD_S
        assert now >= tick - 1e-6  # not woken before it
        phase = (tick - PERIOD_S * group / 4) / PERIOD_S  # its group's quarter of the period
        assert abs(phase - round(phase)) < 1e-6
    # the three of a group woke at the same tick, in one turn: one after another, none between
    rounds = [(g, tick) for g, _, tick, _ in woke]
    assert all(rounds[k:k + 3] == [rounds[k]] * 3 for k in range(0, 36, 3))


def test_a_late_vehicle_waits_for_its_next_tick_not_a_burst():
    clock = ScaledClock(1.0)
    ticks = FleetTicks(clock, PERIOD_S)

    async def main():
        first = await ticks.next()
        await asyncio.sleep(PERIOD_S * 1.5)  # a tick that took longer than a period
        asked = clock.now()
        return first, asked, await ticks.next()

    first, asked, second = asyncio.run(main())
    # not at once to catch up: a tick to come, about a period on at most
    assert asked < second <= asked + 1.5 * PERIOD_S and second >= first + 2 * PERIOD_S - 1e-9


def test_a_timer_that_fires_a_hair_early_does_not_tick_its_group_twice(monkeypatch):
    clock = ScaledClock(1.0)
    ticks = FleetTicks(clock, PERIOD_S)

    async def main():
        first = await ticks.next()
        monkeypatch.setattr(clock, "now", lambda: first - 1e-7)  # woken just before its tick, as if
        return first, await asyncio.wait_for(ticks.next(), 1.0)

    first, second = asyncio.run(main())
    assert np.isclose(second, first + PERIOD_S)


def test_decisions_asked_in_one_turn_are_made_in_one_call_each_its_own(monkeypatch):
    batches = vector_sum_batches(monkeypatch)
    decisions = FleetDecisions()
    ctls = [VectorSumController(RING) for _ in range(5)]
    alone = [VectorSumController(RING) for _ in range(5)]

    async def main():
        return await asyncio.gather(*(decisions.decide(c, frame(k), state_at(0.0, float(k)))
                                      for k, c in enumerate(ctls)))

    got = asyncio.run(main())
    assert batches == [5]
    for k, cmd in enumerate(got):
        want = alone[k].decide(frame(k), state_at(0.0, float(k)))
        assert cmd.reason == want.reason and np.allclose(cmd.vel_ne_mps, want.vel_ne_mps)


def test_an_error_is_its_vehicle_s_and_a_controller_not_batched_is_asked_at_once(monkeypatch):
    decisions = FleetDecisions()
    ctls = [VectorSumController(RING) for _ in range(3)]
    real = VectorSumController.decide_batch

    def third_fails(self, obs):
        if self is ctls[2]:
            raise RuntimeError("the third's bad frame")
        return real(self, obs)

    monkeypatch.setattr(VectorSumController, "decide_rows", classmethod(lambda *a: 1 / 0))
    monkeypatch.setattr(VectorSumController, "decide_batch", third_fails)
    surge = SurgeCastController(120.0)

    async def main():
        asked = [asyncio.ensure_future(decisions.decide(c, frame(k), state_at(0.0, float(k))))
                 for k, c in enumerate(ctls)]
        cancelled = asyncio.ensure_future(decisions.decide(VectorSumController(RING), frame(0), state_at(0.0, 0.0)))
        await asyncio.sleep(0)  # they have asked; their turn is the next
        at_once = await decisions.decide(surge, frame(0), state_at(0.0, 0.0))  # not batched: no turn waited
        waited = any(a.done() for a in asked)
        cancelled.cancel()  # its flight was given up while it waited: the others are answered
        return at_once, waited, await asyncio.gather(*asked, return_exceptions=True)

    at_once, waited, got = asyncio.run(main())
    assert not waited and at_once == SurgeCastController(120.0).decide(frame(0), state_at(0.0, 0.0))
    assert not isinstance(got[0], Exception) and not isinstance(got[1], Exception)
    with pytest.raises(RuntimeError, match="the third's"):
        raise got[2]


def test_if_deciding_together_fails_every_vehicle_asked_hears_it(monkeypatch):
    """An error outside any one controller (its batch_key, say) reaches every vehicle that
    waited: none waits for an answer that never comes."""
    import gasswarm.bridge.fleet_tick as fleet_tick

    decisions = FleetDecisions()
    monkeypatch.setattr(fleet_tick, "decide_together", lambda *a: 1 / 0)

    async def main():
        asked = [decisions.decide(VectorSumController(RING), frame(k), state_at(0.0, float(k))) for k in range(3)]
        return await asyncio.wait_for(asyncio.gather(*asked, return_exceptions=True), 5.0)

    assert all(isinstance(e, RuntimeError) and "ZeroDivisionError" in str(e) for e in asyncio.run(main()))


def test_a_decision_that_raises_stopiteration_leaves_no_vehicle_waiting(monkeypatch):
    """StopIteration cannot be a future's exception: its vehicle gets a RuntimeError, and the
    vehicles after it in the turn their answers."""
    import gasswarm.bridge.fleet_tick as fleet_tick
    from gasswarm.core.command import Command

    decisions = FleetDecisions()
    monkeypatch.setattr(fleet_tick, "decide_together", lambda c, f, s: [StopIteration(), Command.stop("ok")])

    async def main():
        asked = [decisions.decide(VectorSumController(RING), frame(k), state_at(0.0, float(k))) for k in range(2)]
        return await asyncio.wait_for(asyncio.gather(*asked, return_exceptions=True), 5.0)

    first, second = asyncio.run(main())
    assert isinstance(first, RuntimeError) and "StopIteration" in str(first) and second.reason == "ok"

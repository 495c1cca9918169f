"""Vehicles decided together (decide_together) get the commands each would get alone, and each
controller is left as its own decide leaves it: checked against twins decided one by one."""

import copy
import itertools
import math

import numpy as np
from hypothesis import given, settings, strategies as st

from gasswarm.controllers.decide_together import decide_together
from gasswarm.controllers.stopping import StoppingRule, UntilStoppingRule
from gasswarm.controllers.surge_cast import SurgeCastController
from gasswarm.controllers.vector_sum import VectorSumController
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from tests.helpers import vector_sum_batches

RING = SensorGeometry.ring(6, 0.1)


def _same(a, b) -> None:
    if isinstance(a, Exception) or isinstance(b, Exception):
        assert type(a) is type(b) and str(a) == str(b)
        return
    assert (a.hold, a.done, a.outcome, a.reason) == (b.hold, b.done, b.outcome, b.reason)
    np.testing.assert_allclose(a.vel_ne_mps, b.vel_ne_mps, rtol=1e-9, atol=1e-12)


def _tick(rng, k: int, t_s: float, n: int, dead: np.ndarray):
    frames, states = [], []
    for i in range(n):
        values = 100 + 10 * rng.standard_normal(RING.count) + 5.0 * i
        valid = rng.random(RING.count) > dead[i]
        frames.append(SensorFrame(t_s + 0.01 * i, values, values, valid, RING))
        yaw = float("nan") if rng.random() < 0.05 else float(rng.uniform(-math.pi, math.pi))
        pos = np.array([30.0 - 1.2 * 0.1 * k + i, 0.2 * math.sin(k / 7 + i), -5.0])
        states.append(VehicleState(t_s, pos, np.array([-1.2, rng.normal(0, 0.2), 0.0]), 5.0, yaw, True, "GUIDED"))
    return frames, states


def _fly(make, n: int, ticks: int, seed: int, backwards_at: int | None = None):
    rng = np.random.default_rng(seed)
    together = [make() for _ in range(n)]
    alone = copy.deepcopy(together)
    dead = rng.uniform(0, 0.6, n)  # how often each vehicle's sensors drop out
    t_s = 0.0
    for k in range(ticks):
        t_s = 0.0 if k == backwards_at else t_s + rng.uniform(0.05, 0.2)  # a new flight: time runs back
        if rng.random() < 0.1:  # a vehicle whose tick came late sits this one out
            skip = int(rng.integers(n))
        else:
            skip = -1
        frames, states = _tick(rng, k, t_s, n, dead)
        ks = [i for i in range(n) if i != skip]
        got = decide_together([together[i] for i in ks], [frames[i] for i in ks], [states[i] for i in ks])
        for i, cmd in zip(ks, got):
            _same(cmd, alone[i].decide(frames[i], states[i]))
    return together, alone


def vector_sum():
    return VectorSumController(RING)


def stopped_vector_sum():
    return UntilStoppingRule(VectorSumController(RING), StoppingRule(threshold=150.0, no_progress_s=2.0))


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 12), st.integers(1, 60), st.integers(0, 2**31), st.one_of(st.none(), st.integers(1, 59)))
def test_vector_sum_together_is_each_alone(n, ticks, seed, backwards_at):
    together, alone = _fly(vector_sum, n, ticks, seed, backwards_at)
    for a, b in zip(together, alone):  # and each is left as it would be: its next decision agrees
        assert a._t == b._t and len(a.field._t) == len(b.field._t) and (a._last_cmd is None) == (b._last_cmd is None)
        if a._last_cmd is not None:
            np.testing.assert_allclose(a._last_cmd, b._last_cmd, rtol=1e-9, atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(st.integers(2, 8), st.integers(1, 80), st.integers(0, 2**31))
def test_a_stopping_rule_over_vector_sum_together_is_each_alone(n, ticks, seed):
    _fly(stopped_vector_sum, n, ticks, seed)


def test_only_controllers_alike_are_batched_the_rest_alone(monkeypatch):
    batches = vector_sum_batches(monkeypatch)
    fast, slow = VectorSumController(RING, speed_mps=2.0), VectorSumController(RING, speed_mps=1.0)
    assert fast.batch_key() != slow.batch_key() and fast.batch_key() == VectorSumController(RING, speed_mps=2.0).batch_key()
    assert SurgeCastController(120.0).batch_key() is None
    kinds = itertools.cycle([lambda: VectorSumController(RING, speed_mps=2.0), vector_sum, stopped_vector_sum,
                             lambda: SurgeCastController(120.0)])
    _fly(lambda: next(kinds)(), 9, 30, 7)  # two or three of each vector-sum kind, a batch each; surge-cast alone
    assert max(batches) == 3 and set(batches) <= {1, 2, 3}  # one: the others of its kind had no heading


def test_a_failing_batch_decides_each_alone_and_an_error_is_its_vehicle_s_only(monkeypatch):
    ctls = [vector_sum() for _ in range(3)]
    frames, states = _tick(np.random.default_rng(1), 0, 1.0, 3, np.zeros(3))
    states = [VehicleState(s.time_s, s.pos_ned_m, s.vel_ned_mps, 5.0, 0.1, True, "GUIDED") for s in states]
    twins = copy.deepcopy(ctls)
    monkeypatch.setattr(VectorSumController, "decide_rows", classmethod(lambda *a: 1 / 0))
    real = VectorSumController.decide_batch

    def second_fails(self, obs):
        if self is ctls[1]:
            raise RuntimeError("vehicle 2's bad frame")
        return real(self, obs)

    monkeypatch.setattr(VectorSumController, "decide_batch", second_fails)
    got = decide_together(ctls, frames, states)
    assert isinstance(got[1], RuntimeError) and "vehicle 2" in str(got[1])
    monkeypatch.setattr(VectorSumController, "decide_batch", real)
    for k in (0, 2):
        _same(got[k], twins[k].decide(frames[k], states[k]))


def test_a_controller_asked_twice_in_one_call_is_asked_in_turn():
    frames, states = _tick(np.random.default_rng(3), 0, 1.0, 3, np.zeros(3))
    states = [VehicleState(s.time_s, s.pos_ned_m, s.vel_ned_mps, 5.0, 0.1, True, "GUIDED") for s in states]
    c, other = vector_sum(), vector_sum()
    twin, other_twin = copy.deepcopy(c), copy.deepcopy(other)
    later = [SensorFrame(f.time_s + 0.05, f.values, f.values, f.valid, RING) for f in frames]
    got = decide_together([c, other, c], [frames[0], frames[1], later[2]], [states[0], states[1], states[2]])
    for cmd, want in zip(got, [twin.decide(frames[0], states[0]), other_twin.decide(frames[1], states[1]),
                               twin.decide(later[2], states[2])]):
        _same(cmd, want)
    assert c._t == twin._t


def test_a_state_that_is_no_state_is_its_vehicle_s_error_only():
    frames, states = _tick(np.random.default_rng(4), 0, 1.0, 4, np.zeros(4))
    states = [VehicleState(s.time_s, s.pos_ned_m, s.vel_ned_mps, 5.0, 0.1, True, "GUIDED") for s in states]
    bad = VehicleState(1.0, states[2].pos_ned_m, states[2].vel_ned_mps, 5.0, None, True, "GUIDED")  # no yaw at all
    for make in (vector_sum, stopped_vector_sum):  # the batch's own check of the state, and the rule's first
        ctls = [make() for _ in range(4)]
        twins = copy.deepcopy(ctls)
        got = decide_together(ctls, frames, states[:2] + [bad] + states[3:])
        assert isinstance(got[2], TypeError)
        for k in (0, 1, 3):
            _same(got[k], twins[k].decide(frames[k], states[k]))


def test_two_rules_over_one_controller_ask_it_in_turn():
    inner = vector_sum()
    twin = copy.deepcopy(inner)
    rules = [UntilStoppingRule(inner, StoppingRule()), UntilStoppingRule(inner, StoppingRule())]
    frames, states = _tick(np.random.default_rng(5), 0, 1.0, 2, np.zeros(2))
    states = [VehicleState(s.time_s, s.pos_ned_m, s.vel_ned_mps, 5.0, 0.1, True, "GUIDED") for s in states]
    got = decide_together(rules, frames, states)
    for cmd, f, s in zip(got, frames, states):
        _same(cmd, twin.decide(f, s))
    assert inner._t == twin._t and len(inner.field._t) == len(twin.field._t)

"""PluginGuard: each way a plugin breaks the contract becomes what the runner handles, named
for the plugin; OneAtATime flies a decide-only plugin in a batch, robot by robot, the same."""

import math

import numpy as np
import pytest

from gasswarm.controllers.one_at_a_time import OneAtATime
from gasswarm.controllers.plugin_guard import PluginFault, PluginGuard, guard_of
from gasswarm.core.batch import BatchObservation, SharedReadings
from gasswarm.core.command import Command
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm_moth.moth import MothCast

from tests.plugin_samples import Northward

RING = SensorGeometry.ring(6, 0.25)
LABEL = "controller plugin 'north' (tests.plugin_samples:Northward)"


def guarded(**kw):
    return PluginGuard(Northward(RING, fail_after=0, **kw), LABEL)


@pytest.mark.parametrize("how, says", [
    ("raise", f"{LABEL}: decide raised ZeroDivisionError: the plugin divided by zero"),
    ("none", f"{LABEL}: decide returned NoneType None, not a Command"),
    ("shape", f"{LABEL}: decide returned vel_ne_mps=(1.0, 0.0, 0.0): it must be (north, east) in m/s"),
])
def test_a_broken_decide_is_a_fault_naming_the_plugin(how, says):
    with pytest.raises(PluginFault) as e:
        guarded(how=how).decide(None, None)
    assert str(e.value) == says


def test_a_nan_velocity_holds_the_vehicle_with_the_plugin_named():
    cmd = guarded(how="nan").decide(None, None)
    assert cmd.hold and cmd.vel_ne_mps == (0.0, 0.0) and cmd.reason.startswith(LABEL) and "non-finite" in cmd.reason


def test_a_slow_decide_is_logged_once():
    said = []
    g = PluginGuard(Northward(RING, fail_after=0, how="block", block_s=0.05), LABEL, slow_s=0.01)
    g.log = said.append
    g.decide(None, None)
    g.decide(None, None)
    assert len(said) == 1 and said[0].startswith(f"{LABEL}: decide took") and g.worst_decide_s >= 0.05
    assert g.busy_s() == 0.0


def test_the_guard_passes_the_contract_through():
    class Listener(Northward):
        listens = True

        def hear(self, peer_id, pos_ne_m, value):
            self.heard = (peer_id, value)

    inner = Listener(RING)
    g = PluginGuard(inner, LABEL)
    assert g.listens and g.decide(None, None) == Command(vel_ne_mps=(1.0, 0.0), reason="north")
    g.hear(3, (1.0, 2.0), 7.0)
    assert inner.heard == (3, 7.0)


def obs_for(rng, E=3, R=2, wind=True):
    values = rng.uniform(0, 10, size=(E, R, 6))
    yaw = rng.uniform(-math.pi, math.pi, size=(E, R))
    basis = np.stack([[RING.rotate_to_ned(yaw[e, r]) for r in range(R)] for e in range(E)])
    return BatchObservation(values, np.ones(values.shape, bool), basis, rng.uniform(-5, 5, size=(E, R, 2)), 0.1,
                            wind_ne_mps=np.broadcast_to([0.0, 2.0], (E, R, 2)).copy() if wind else None,
                            yaw_rad=yaw)


def test_one_at_a_time_decides_as_one_instance_per_robot_would():
    rng = np.random.default_rng(4)
    batch = OneAtATime(lambda g: MothCast(g, threshold=5.0))
    alone = [[MothCast(RING, threshold=5.0) for _ in range(2)] for _ in range(3)]
    for step in range(30):
        obs = obs_for(rng, wind=step < 20)
        cmd = batch.decide_batch(obs)
        for e in range(3):
            for r in range(2):
                frame = batch._frame(obs, e, r)
                want = alone[e][r].decide(frame, batch._state(obs, e, r, obs.yaw_rad[e, r]))
                assert np.allclose(cmd.vel_ne_mps[e, r], want.vel_ne_mps, atol=1e-12) and cmd.hold[e, r] == want.hold
                # the robot's own layout in the body frame, recovered from the rotated basis
                assert np.allclose(frame.geometry.positions_body_m, RING.positions_body_m, atol=1e-12)


def test_one_at_a_time_hands_fresh_shared_readings_to_a_listening_plugin():
    heard = []

    class Listener(Northward):
        listens = True

        def hear(self, peer_id, pos_ne_m, value):
            heard.append((peer_id, tuple(pos_ne_m), value))

    batch = OneAtATime(lambda g: Listener(g))
    obs = obs_for(np.random.default_rng(1), E=1, R=2)
    pos = np.array([[[[0, 0], [4.0, 5.0]], [[1.0, 1.0], [0, 0]]]])
    shared = SharedReadings(pos, np.array([[[0, 9.0], [8.0, 0]]]), np.array([[[False, True], [True, False]]]))
    batch.decide_batch(BatchObservation(**{**obs.__dict__, "shared": shared}))
    assert batch.listens and sorted(heard) == [(0, (1.0, 1.0), 8.0), (1, (4.0, 5.0), 9.0)]


def test_a_plugin_cannot_end_with_one_of_the_runners_own_outcomes_nor_pass_odd_values():
    class Odd(Northward):
        def decide(self, frame, state):
            return Command(vel_ne_mps=(np.float32(1.5), np.int64(2)), hold=np.bool_(False), done=True,
                           outcome="mode_changed")

    cmd = PluginGuard(Odd(RING), LABEL).decide(None, None)
    assert cmd.outcome == "plugin:mode_changed" and type(cmd.hold) is bool and type(cmd.vel_ne_mps[0]) is float
    assert PluginGuard(Northward(RING), LABEL).decide(None, None).outcome == ""

    class Huge(Northward):
        def decide(self, frame, state):
            return Command(vel_ne_mps=(10 ** 400, 0))

    with pytest.raises(PluginFault, match="it must be \\(north, east\\) in m/s"):
        PluginGuard(Huge(RING), LABEL).decide(None, None)


def test_the_guard_is_found_under_a_stopping_rule_so_the_bridge_gives_it_its_log():
    from gasswarm.config.controller_registry import build_controller

    ctl = build_controller("plugin", RING, **{"class": "tests.plugin_samples:Northward",
                                              "stopping": {"source_threshold": 5.0}})
    guard = guard_of(ctl)
    assert isinstance(guard, PluginGuard) and ctl is not guard and isinstance(guard.inner, Northward)
    assert guard_of(build_controller("vector_sum", RING)) is None

"""When a seeking vehicle's seek ends at its stand-off behind the vehicle at the source
(guidance.py's _queued_behind): held back by the separation layer, behind any vehicle at the
source; waiting by its controller's choice, behind the finder itself only."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gasswarm.bridge.guidance import STANDOFF_SETTLE_S, GuidanceLoop
from gasswarm.bridge.mission import Phase
from gasswarm.bridge.swarm_picture import SwarmPicture
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.config.flight import FlightConfig
from gasswarm.core.clock import ScaledClock
from tests.bridge.test_swarm_picture import _Link

LIMITS = SimpleNamespace(min_separation_m=2.0, separation_buffer_m=1.0)  # keep 3 m


def flight(me_at, speed_mps=0.1, acted_s=-math.inf):
    finder = SimpleNamespace(name="finder", link=_Link(1, (0.0, 0.0)), phase=Phase.LANDED, outcome="source_found",
                             last_level=None, at_source=True)
    queued = SimpleNamespace(name="queued", link=_Link(2, (0.0, -3.5)), phase=Phase.LANDED, outcome="held_off",
                             last_level=None, at_source=True)
    me = SimpleNamespace(name="me", link=_Link(3, me_at), phase=Phase.SEEKING, outcome="", last_level=None,
                         at_source=False, envelope=SimpleNamespace(limits=LIMITS), separation_acted_s=acted_s,
                         nearest_m=3.4, queued_since_s=None)
    runs = [finder, queued, me]
    loop = GuidanceLoop(FlightConfig(), ScaledClock(1.0), None, SwarmPicture(runs), runs, None, lambda m: None)
    state = VehicleState(0.0, np.array([*me_at, -5.0]), np.array([speed_mps, 0.0, 0.0]), 0.0, 5.0, True, "GUIDED")
    return loop, me, state


def queued_behind(me_at, **kw):
    """What the vehicle at me_at queues behind after standing there for the settling time."""
    loop, me, state = flight(me_at, **kw)
    out = [loop._queued_behind(me, state, state, t) for t in (10.0, 10.0 + STANDOFF_SETTLE_S)]
    assert out[0] is None  # never at once: it must stand there first
    return out[1]


def test_a_vehicle_waiting_by_its_own_choice_near_the_finder_ends_its_seek_behind_it():
    assert queued_behind((0.0, 4.5)) == "finder"  # 4.5 m: swarm_belief's stand-off, the finder off its place


def test_one_merely_slow_near_a_queued_vehicle_does_not_join_a_queue_far_from_the_finder():
    assert queued_behind((0.0, -7.0)) is None  # 3.5 m behind the queued one, 7 m from the finder


def test_held_back_by_the_separation_layer_it_queues_behind_any_vehicle_at_the_source():
    assert queued_behind((0.0, -7.0), acted_s=10.5) == "queued"


@pytest.mark.parametrize("where, speed", [((0.0, 4.5), 0.8), ((0.0, 6.5), 0.1)])
def test_not_while_it_moves_or_beyond_reach(where, speed):
    assert queued_behind(where, speed_mps=speed) is None

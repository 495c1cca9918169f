"""Wall-following: a command into a wall of the site map turns along it, to an open end."""

import numpy as np
import pytest

from gasswarm.bridge.safety_envelope import SafetyEnvelope
from gasswarm.bridge.wall_following import closed_ends, follow_walls
from gasswarm.core.envelope_limits import EnvelopeLimits
from gasswarm.core.geofence import PolygonFence
from gasswarm.core.walls import Walls

ROOM = PolygonFence(((-10.0, -5.0), (10.0, -5.0), (10.0, 35.0), (-10.0, 35.0)))
CHICANE = Walls(((-10.0, 12.0, 2.0, 12.0), (-2.0, 20.0, 10.0, 20.0)))


def test_the_chicane_s_ends_at_the_room_s_side_are_closed_and_the_others_open():
    np.testing.assert_array_equal(closed_ends(EnvelopeLimits(fence=ROOM, walls=CHICANE)), [[True, False], [False, True]])
    # with no fence the room's side closes nothing; a gap to another wall narrower than 2 (clearance + stand-off) does
    np.testing.assert_array_equal(closed_ends(EnvelopeLimits(walls=CHICANE)), [[False, False], [False, False]])
    close = Walls(((0.0, 0.0, 0.0, 10.0), (3.0, 10.0, 3.0, 20.0)))
    np.testing.assert_array_equal(closed_ends(EnvelopeLimits(walls=close)), [[False, True], [True, False]])


def test_square_on_it_turns_to_the_open_end_at_the_same_speed():
    limits = EnvelopeLimits(fence=ROOM, walls=CHICANE, max_speed_mps=2.0)
    # 2 m east of the second wall, at north 4: its ends at -2 (open) and 10 (closed by the room) are 6 m away each
    v = follow_walls(limits, np.array([4.0, 22.0]), np.array([0.0, -1.0]))
    np.testing.assert_allclose(v, [-1.0, 0.0], atol=1e-9)


def test_along_it_towards_a_closed_end_it_turns_back():
    limits = EnvelopeLimits(fence=ROOM, walls=CHICANE, max_speed_mps=2.0)
    v = follow_walls(limits, np.array([6.0, 22.0]), np.array([0.5, -1.0]))  # into it, a little north: the closed end
    assert v[0] < 0 and abs(v[1]) < 1e-9 and np.hypot(*v) == pytest.approx(np.hypot(0.5, 1.0))


@pytest.mark.parametrize("pos,vel", [((4.0, 30.0), (0.0, -1.0)),  # far from every wall
                                     ((4.0, 22.0), (0.0, 1.0)),  # near one, flying away from it
                                     ((4.0, 22.0), (0.0, 0.0))])  # hovering
def test_far_from_a_wall_or_not_into_it_the_command_is_untouched(pos, vel):
    limits = EnvelopeLimits(fence=ROOM, walls=CHICANE)
    np.testing.assert_array_equal(follow_walls(limits, np.array(pos), np.array(vel)), vel)
    np.testing.assert_array_equal(follow_walls(EnvelopeLimits(), np.array(pos), np.array(vel)), vel)  # no walls


def test_a_goal_behind_a_wall_open_at_both_ends_is_reached_round_one():
    """The reviewer's case: a vehicle at (-8, 1) for a goal at (8, 0) behind a wall from (0, -10)
    to (0, 10). Without keeping the way it chose, it swung between the goal's side and the
    nearer end, and stood at the wall (-2.5 m, e 1.9-2.3) for good."""
    walls = Walls(((0.0, -10.0, 0.0, 10.0),))
    limits = EnvelopeLimits(max_speed_mps=2.0, walls=walls)
    env = SafetyEnvelope(limits)
    pos, vel, held = np.array([-8.0, 1.0, -5.0]), np.zeros(3), np.full((1, 1, 2), np.nan)
    goal, track = np.array([8.0, 0.0]), []
    for _ in range(1500):
        to_goal = goal - pos[:2]
        want = to_goal / max(np.linalg.norm(to_goal), 1e-9) * min(1.0, np.linalg.norm(to_goal))
        want = follow_walls(limits, pos[:2], want, held)
        cmd = env.apply(np.array([*want, 0.0]), pos, 5.0, np.empty((0, 3)), 0.1).vel_ned_mps
        vel += (cmd - vel) * 0.3
        before = pos[:2].copy()
        pos = pos + vel * 0.1
        assert not walls.crossed(before, pos[:2])
        track.append(pos[:2].copy())
    assert np.linalg.norm(pos[:2] - goal) < 0.5
    assert min(walls.clearance_m(p) for p in track) > limits.wall_clearance_m


def test_the_way_chosen_is_forgotten_far_from_the_wall():
    limits = EnvelopeLimits(walls=CHICANE)
    held = np.array([[[1.0, 1.0]]])  # along the second wall, north
    follow_walls(limits, np.array([0.0, 60.0]), np.array([0.0, -1.0]), held)  # 40 m east of it, still towards it
    assert np.isnan(held).all()


@pytest.mark.parametrize("vel", [(2e154, 0.0), (float("nan"), 1.0), (float("inf"), 0.0)])
def test_an_absurd_command_passes_through_for_the_envelope_to_stop(vel):
    """A controller's NaN, inf or 2e154 (whose square overflowed a Python float and ended the
    flight, the second review found) is the envelope's to turn into a stop: no exception here."""
    limits = EnvelopeLimits(fence=ROOM, walls=CHICANE)
    out = follow_walls(limits, np.array([4.0, 22.0]), np.array(vel), np.full((1, 1, 2), np.nan))
    np.testing.assert_array_equal(out, vel)

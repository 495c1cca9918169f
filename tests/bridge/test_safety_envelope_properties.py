"""The envelope's bounds, proven by property-based tests (hypothesis): whatever the command
(NaN and inf too), the neighbours (0-30, anywhere, given way to or not, discs of any size) and
the fence (convex or concave, corners of 15-170 degrees), what leaves is finite, within
max_speed_mps and max_climb_mps, within every edge's stopping law at once, and from outside the
fence it points back in; and within every wall's law, the site map's. Then closed loop: the
mock's fitted PX4 SIH and ArduCopter responses, flown into random corners at full speed, never
leave the fence, and flown at random walls never reach them."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from gasswarm.bridge.safety_envelope import RETURN_SPEED_MPS, SafetyEnvelope
from gasswarm.bridge.wall_following import follow_walls
from gasswarm.core.envelope_limits import EnvelopeLimits
from gasswarm.core.geofence import CircleFence, PolygonFence
from gasswarm.core.halfplanes import closest_in_halfplanes
from gasswarm.core.walls import Walls
from gasswarm.autopilots.dynamics import MultirotorDynamics
from gasswarm.autopilots.mock.motion import PHYSICS_STEP_S as STEP_S  # the mock's own step
from gasswarm.core.response import ARDUCOPTER_SITL, PX4_SIH

PROPERTY = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
CLOSED_LOOP = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
DT = 0.1

anything = st.floats(allow_nan=True, allow_infinity=True, width=64)
moderate = st.floats(-40.0, 40.0)


def interior_angles_deg(v: np.ndarray) -> np.ndarray:
    """Each vertex's interior angle (degrees) of a simple polygon, either winding."""
    prev, nxt = np.roll(v, 1, axis=0) - v, np.roll(v, -1, axis=0) - v
    cross = prev[:, 0] * nxt[:, 1] - prev[:, 1] * nxt[:, 0]
    ang = np.degrees(np.arctan2(np.abs(cross), (prev * nxt).sum(-1)))
    area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    reflex = np.sign(cross) == np.sign(area2)  # turning the other way from the winding
    return np.where(reflex, 360.0 - ang, ang)


@st.composite
def wedges(draw):
    """A corner of 15-170 degrees at the origin, opening in any direction, 150 m deep."""
    angle = math.radians(draw(st.floats(15.0, 170.0)))
    turn = draw(st.floats(0.0, 2 * math.pi))
    half = angle / 2
    pts = [(0.0, 0.0)] + [(150.0 * math.cos(turn + s * half), 150.0 * math.sin(turn + s * half)) for s in (-1, 1)]
    return PolygonFence(tuple(pts))


@st.composite
def star_polygons(draw):
    """Random simple polygons, convex or concave (star-shaped about the origin), every corner
    between 15 and 345 degrees inside."""
    k = draw(st.integers(3, 9))
    gaps = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=k, max_size=k)))
    angles = np.cumsum(gaps) / gaps.sum() * 2 * np.pi
    radii = np.array(draw(st.lists(st.floats(15.0, 60.0), min_size=k, max_size=k)))
    v = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=-1)
    if draw(st.booleans()):
        v = v[::-1]  # the other winding
    inner = interior_angles_deg(v)
    assume(np.all(inner >= 15.0) and np.all(inner <= 345.0))
    return PolygonFence(tuple(map(tuple, v)))


fences = st.one_of(wedges(), star_polygons(), st.builds(lambda r: CircleFence((0.0, 0.0), r), st.floats(5.0, 80.0)))


@st.composite
def limits(draw, fence=None):
    return EnvelopeLimits(
        max_speed_mps=draw(st.floats(0.5, 10.0)), max_climb_mps=draw(st.floats(0.2, 3.0)),
        max_accel_mps2=draw(st.floats(0.5, 10.0)), min_separation_m=draw(st.floats(0.5, 5.0)),
        separation_buffer_m=draw(st.floats(0.0, 3.0)), braking_decel_mps2=draw(st.floats(0.3, 6.0)),
        response_time_s=draw(st.floats(0.0, 2.0)), fence=fence, alt_min_m=draw(st.one_of(st.none(), st.floats(0.5, 3))),
        alt_max_m=draw(st.one_of(st.none(), st.floats(5.0, 30.0))))


@st.composite
def neighbourhoods(draw):
    k = draw(st.integers(0, 30))
    pos = np.array(draw(st.lists(st.tuples(moderate, moderate, st.floats(-20.0, 0.0)), min_size=k, max_size=k))).reshape(-1, 3)
    give_way = np.array(draw(st.lists(st.booleans(), min_size=k, max_size=k)), dtype=bool)
    ids = np.array(draw(st.lists(st.integers(1, 254), min_size=k, max_size=k)), dtype=int)
    radii = np.array(draw(st.lists(st.floats(0.0, 10.0), min_size=k, max_size=k)))
    return pos, give_way, ids, radii


def _assert_bounds(v, L):
    assert np.all(np.isfinite(v)), v
    assert math.hypot(v[0], v[1]) <= L.max_speed_mps + 1e-9, (v, L.max_speed_mps)
    assert abs(v[2]) <= L.max_climb_mps + 1e-9, (v, L.max_climb_mps)


@PROPERTY
@given(fences.flatmap(lambda f: st.tuples(st.just(f), limits(f))), neighbourhoods(),
       st.tuples(anything, anything, anything), st.tuples(moderate, moderate), st.floats(0.0, 20.0),
       st.one_of(st.none(), st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-3, 3))),
       st.floats(0.0, 1.0))
def test_what_leaves_is_finite_and_within_speed_climb_and_every_edge_s_law(fence_and_limits, hood, wanted, pos_ne,
                                                                           alt_m, previous, dt_s):
    fence, L = fence_and_limits
    others, give_way, ids, radii = hood
    env = SafetyEnvelope(L, own_id=100)
    env.reset(None if previous is None else np.array(previous))
    pos = np.array([pos_ne[0], pos_ne[1], -alt_m])
    v = env.apply(np.array(wanted, dtype=float), pos, alt_m, others, dt_s, give_way, ids, radii).vel_ned_mps
    _assert_bounds(v, L)
    h = v[:2]
    edges = fence.edges(pos[:2])
    if fence.inside(pos[:2]) or np.min(edges.distance_m) <= 1e-9:  # on an edge counts as inside
        caps = env.fence_caps(edges.distance_m, float(np.hypot(*h)))
        # some command within max_speed keeps every edge's law (not in a gap narrower than two
        # stand-offs, or at a vertex too sharp to leave at max_speed)
        some, feasible = closest_in_halfplanes(np.zeros(2), edges.towards, env.fence_caps(edges.distance_m, L.max_speed_mps))
        if feasible and np.hypot(*some) <= L.max_speed_mps:
            assert np.all(edges.towards @ h <= caps + 1e-6), (edges.towards @ h - caps).max()
    else:
        nearest = edges.nearest_ne_m[int(np.argmin(edges.distance_m))]
        inward = nearest - pos[:2]
        assert h @ inward > 0  # back in, straight towards the fence
        assert np.hypot(*h) >= min(RETURN_SPEED_MPS, L.max_speed_mps) - 1e-9
        # no speed along the edge: parallel to the way in
        assert abs(h[0] * inward[1] - h[1] * inward[0]) <= 1e-6 * np.linalg.norm(inward) * max(np.hypot(*h), 1.0)


@PROPERTY
@given(fences.flatmap(lambda f: st.tuples(st.just(f), limits(f))), st.tuples(anything, anything, anything),
       st.tuples(anything, anything, anything), anything,
       st.lists(st.tuples(anything, anything, anything), max_size=4), st.lists(anything, min_size=4, max_size=4))
def test_no_input_at_all_takes_the_command_past_its_bounds(fence_and_limits, wanted, pos, alt_m, others, radii):
    """NaN and inf anywhere: in the command, the position, the altitude, the neighbours and their discs."""
    _, L = fence_and_limits
    others = np.array(others, dtype=float).reshape(-1, 3)
    env = SafetyEnvelope(L, own_id=3)
    v = env.apply(np.array(wanted, dtype=float), np.array(pos, dtype=float), alt_m, others, DT,
                  np.zeros(len(others), bool), np.arange(len(others)) + 10, np.array(radii[:len(others)])).vel_ned_mps
    _assert_bounds(v, L)


@PROPERTY
@given(limits(), neighbourhoods(), st.tuples(anything, anything, anything))
def test_however_many_neighbours_push_the_command_stays_within_the_limits(L, hood, wanted):
    """Before: each neighbour to give way to added its push after the speed limit (20 gave 10 m/s
    against a 2 m/s limit)."""
    others, give_way, ids, radii = hood
    env = SafetyEnvelope(L, own_id=7)
    env.reset(np.zeros(3))
    v = env.apply(np.array(wanted, dtype=float), np.array([0.0, 0.0, -5.0]), 5.0, others, DT, give_way, ids,
                  radii).vel_ned_mps
    _assert_bounds(v, L)


# ------------------------------------------------------------------ closed loop
SHIPPED = {  # the shipped SITL scenarios' limits (configs/sitl_px4.yaml, sitl_ardupilot.yaml)
    "px4": (PX4_SIH, dict(max_speed_mps=3.0, max_accel_mps2=6.0, braking_decel_mps2=0.5, response_time_s=1.4)),
    "ardupilot": (ARDUCOPTER_SITL, dict(max_speed_mps=3.0, max_accel_mps2=6.0, braking_decel_mps2=2.0,
                                        response_time_s=0.6)),
}


def fly_into(fence, flavour: str, start_ne, heading_rad: float, seconds: float = 40.0, delay_ticks: int = 1):
    """The mock's fitted response of `flavour` flown at full speed along a heading, the envelope
    deciding at 10 Hz on positions `delay_ticks` old: the farthest it got outside the fence (m)."""
    model, kw = SHIPPED[flavour]
    L = EnvelopeLimits(**kw, fence=fence)
    dyn = MultirotorDynamics.responding_like(model)
    dyn.pos_ned_m = np.array([start_ne[0], start_ne[1], -5.0])
    env = SafetyEnvelope(L)
    env.reset(np.zeros(3))
    wanted = np.array([math.cos(heading_rad), math.sin(heading_rad), 0.0]) * L.max_speed_mps
    seen = [dyn.pos_ned_m.copy()] * (delay_ticks + 1)
    cmd, worst = np.zeros(3), 0.0
    for k in range(int(seconds / STEP_S)):
        if k % round(DT / STEP_S) == 0:
            cmd = env.apply(wanted, seen[-(delay_ticks + 1)], 5.0, np.empty((0, 3)), DT).vel_ned_mps
            seen.append(dyn.pos_ned_m.copy())
        dyn.step(cmd, STEP_S)
        worst = max(worst, fence.distance_outside(dyn.pos_ned_m[:2]))
    return worst


@CLOSED_LOOP
@given(st.sampled_from(["px4", "ardupilot"]), st.floats(15.0, 170.0), st.floats(0.0, 2 * math.pi),
       st.floats(-0.9, 0.9), st.floats(20.0, 60.0))
def test_the_fitted_responses_flown_into_any_corner_never_leave_the_fence(flavour, angle_deg, turn, aim, depth_m):
    """A corner of 15-170 degrees; the vehicle starts `depth_m` inside along its bisector and
    flies at the shipped max_speed towards the corner (aim: off the bisector, as a fraction of
    the half angle). Before: 1.9 m out at 60 degrees (PX4), 2.2-3.6 m at 30 (ArduCopter)."""
    half = math.radians(angle_deg) / 2
    reach = 300.0 / math.cos(half)  # the far edge 300 m from the corner, whatever its angle
    pts = [(0.0, 0.0)] + [(reach * math.cos(turn + s * half), reach * math.sin(turn + s * half)) for s in (-1, 1)]
    fence = PolygonFence(tuple(pts))
    start = (depth_m * math.cos(turn), depth_m * math.sin(turn))
    heading = turn + math.pi + aim * half
    assert fly_into(fence, flavour, start, heading) <= 0.01


@CLOSED_LOOP
@given(st.sampled_from(["px4", "ardupilot"]), star_polygons(), st.floats(0.0, 2 * math.pi))
def test_the_fitted_responses_never_leave_a_random_polygon(flavour, fence, heading):
    start = np.zeros(2)  # star-shaped about the origin: inside
    assume(fence.inside(start) and np.min(fence.edges(start).distance_m) > 3.0)
    assert fly_into(fence, flavour, start, heading, seconds=60.0) <= 0.01


@pytest.mark.parametrize("flavour,angle_deg", [("px4", 60.0), ("px4", 30.0), ("ardupilot", 30.0)])
def test_the_review_s_corners_hold(flavour, angle_deg):
    """Finding 6, the review's closed loop: 3 m/s into a corner with the shipped SITL limits and
    the fitted responses. Before: PX4 1.9 m out at 60 degrees and 2.5-3.0 m at 30, ArduCopter
    2.2-3.6 m at 30 (99.5 s of 120 outside)."""
    t = math.radians(angle_deg) / 2
    fence = PolygonFence(((0.0, 0.0), (-200.0, -200.0 * math.tan(t)), (-200.0, 200.0 * math.tan(t))))
    assert fly_into(fence, flavour, (-60.0, 0.0), 0.0, seconds=120.0) <= 0.01


# ------------------------------------------------------------------ the site map's walls
wall_segments = st.tuples(moderate, moderate, moderate, moderate).filter(lambda w: math.hypot(w[2] - w[0], w[3] - w[1]) > 1.0)


@PROPERTY
@given(st.lists(wall_segments, min_size=1, max_size=4), st.one_of(st.none(), fences), st.floats(0.3, 3.0),
       st.tuples(anything, anything, anything), st.tuples(moderate, moderate))
def test_what_leaves_keeps_every_wall_s_stopping_law(segments, fence, clearance, wanted, pos_ne):
    """Outside every wall's clearance (and inside the fence, if any), whatever the command: finite,
    within the speed, and its speed towards each wall's nearest point within that wall's law
    taken at the speed that leaves, when some command keeps them all."""
    walls = Walls(tuple(segments))
    pos = np.array([*pos_ne, -5.0])
    assume(walls.clearance_m(pos[:2]) >= clearance and (fence is None or fence.inside(pos[:2])))
    L = EnvelopeLimits(max_speed_mps=5.0, fence=fence, walls=walls, wall_clearance_m=clearance)
    env = SafetyEnvelope(L)
    v = env.apply(np.array(wanted, dtype=float), pos, 5.0, np.empty((0, 3)), DT).vel_ned_mps
    assert np.all(np.isfinite(v)) and math.hypot(v[0], v[1]) <= L.max_speed_mps + 1e-9
    e = walls.edges(pos[:2])
    shifted = e.distance_m - clearance
    fence_rows = (fence.edges(pos[:2]).towards, env.fence_caps(fence.edges(pos[:2]).distance_m, L.max_speed_mps)) \
        if fence is not None else (np.empty((0, 2)), np.empty(0))
    # feasible within the top speed (in a narrow corner of two walls the ways off both may all be
    # faster: hypothesis found one at 5.4 m/s against 5; the least bad is taken there)
    _, feasible = closest_in_halfplanes(np.zeros(2), np.concatenate([e.towards, fence_rows[0]]),
                                        np.concatenate([env.fence_caps(shifted, L.max_speed_mps), fence_rows[1]]),
                                        max_norm=L.max_speed_mps)
    if feasible:
        h = v[:2]
        speed = float(np.hypot(*h))
        assert np.all(e.towards @ h <= env.fence_caps(shifted, speed) + 1e-6)
        if fence is not None:  # and the fence's laws with them
            f = fence.edges(pos[:2])
            assert np.all(f.towards @ h <= env.fence_caps(f.distance_m, speed) + 1e-6)


def fly_at_wall(flavour: str, wall, start_ne, heading_rad: float, seconds: float = 30.0, follow: bool = False,
                fence=None):
    """The fitted response of `flavour` flown at full speed along a heading past one wall (or
    several: a tuple of them), the envelope (and with `follow` the guidance's wall-following
    before it) deciding at 10 Hz on positions a tick old: (the closest it came to a wall,
    whether a step crossed one, the farthest it got outside `fence`)."""
    model, kw = SHIPPED[flavour]
    walls = Walls(wall if isinstance(wall[0], tuple) else (wall,))
    L = EnvelopeLimits(**kw, walls=walls, wall_clearance_m=1.0, fence=fence)
    dyn = MultirotorDynamics.responding_like(model)
    dyn.pos_ned_m = np.array([start_ne[0], start_ne[1], -5.0])
    env = SafetyEnvelope(L)
    env.reset(np.zeros(3))
    wanted = np.array([math.cos(heading_rad), math.sin(heading_rad), 0.0]) * L.max_speed_mps
    seen = [dyn.pos_ned_m.copy()] * 2
    cmd, closest, crossed, out = np.zeros(3), math.inf, False, 0.0
    held = np.full((1, 1, 2), np.nan)
    for k in range(int(seconds / STEP_S)):
        if k % round(DT / STEP_S) == 0:
            ask = wanted.copy()
            if follow:
                ask[:2] = follow_walls(L, seen[-2][:2], ask[:2], held)
            cmd = env.apply(ask, seen[-2], 5.0, np.empty((0, 3)), DT).vel_ned_mps
            seen.append(dyn.pos_ned_m.copy())
        before = dyn.pos_ned_m[:2].copy()
        dyn.step(cmd, STEP_S)
        closest = min(closest, walls.clearance_m(dyn.pos_ned_m[:2]))
        crossed |= walls.crossed(before, dyn.pos_ned_m[:2])
        if fence is not None:
            out = max(out, fence.distance_outside(dyn.pos_ned_m[:2]))
    return closest, crossed, out


@CLOSED_LOOP
@given(st.sampled_from(["px4", "ardupilot"]), st.floats(0.0, 2 * math.pi), st.floats(-1.4, 1.4),
       st.floats(5.0, 30.0), st.floats(2.0, 40.0), st.booleans())
def test_the_fitted_responses_flown_at_a_wall_never_reach_it(flavour, turn, aim, depth_m, length_m, follow):
    """A wall `length_m` long across the way at any angle; the vehicle starts `depth_m` from its
    middle and flies at the shipped max_speed at it (aim: off square, radians), with and without
    the wall-following: never through it, never within its clearance (1 m) by more than 0.01 m,
    as it never leaves a fence by more."""
    n = np.array([math.cos(turn), math.sin(turn)])  # from the wall towards the start
    t = np.array([-n[1], n[0]])
    a, b = -t * length_m / 2, t * length_m / 2
    start = n * depth_m
    heading = math.atan2(-n[1], -n[0]) + aim
    closest, crossed, _ = fly_at_wall(flavour, (*a, *b), start, heading, follow=follow)
    assert not crossed and closest >= 1.0 - 0.01, closest


ROOM = PolygonFence(((-10.0, -5.0), (10.0, -5.0), (10.0, 35.0), (-10.0, 35.0)))  # configs/turbulent_walls.yaml's
CHICANE = ((-10.0, 12.0, 2.0, 12.0), (-2.0, 20.0, 10.0, 20.0))


@CLOSED_LOOP
@given(st.sampled_from(["px4", "ardupilot"]), st.floats(-7.0, 7.0), st.floats(23.0, 32.0), st.floats(0.0, 2 * math.pi),
       st.booleans())
def test_the_fitted_responses_in_the_chicane_keep_the_fence_and_the_walls_at_once(flavour, n0, e0, heading, follow):
    """The room and walls of configs/turbulent_walls.yaml: from anywhere between the second wall
    and the room's east side, at full speed in any direction for 40 s (into the corners that the
    walls make with the fence too): never out of the fence, never through a wall, never inside a
    wall's clearance, by more than 0.01 m."""
    closest, crossed, out = fly_at_wall(flavour, CHICANE, (n0, e0), heading, seconds=40.0, follow=follow, fence=ROOM)
    assert not crossed and closest >= 1.0 - 0.01 and out <= 0.01, (closest, out)

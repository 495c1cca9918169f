import math

import numpy as np
import pytest

from gasswarm.bridge.safety_envelope import SafetyEnvelope, separation_range_for
from gasswarm.core.envelope_limits import EnvelopeLimits
from gasswarm.core.geofence import CircleFence, PolygonFence
from gasswarm.core.walls import Walls

DT = 0.1


def fly(envelope: SafetyEnvelope, wanted, pos, steps=400, lag_s=0.3, delay_ticks=2, neighbours=lambda p: []):
    """A point vehicle with first-order velocity lag whose position reaches the envelope
    `delay_ticks` late (telemetry latency): returns the positions flown."""
    pos = np.array(pos, dtype=float)
    vel = np.zeros(3)
    seen = [pos.copy()] * (delay_ticks + 1)
    track = []
    for _ in range(steps):
        p_seen = seen[-(delay_ticks + 1)]
        cmd = envelope.apply(np.asarray(wanted(p_seen), dtype=float), p_seen, -p_seen[2], np.array(neighbours(p_seen)).reshape(-1, 3), DT).vel_ned_mps
        vel += (cmd - vel) * min(DT / lag_s, 1.0)
        pos = pos + vel * DT
        seen.append(pos.copy())
        track.append(pos.copy())
    return np.array(track)


def test_speed_and_acceleration_limits():
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=2.0, max_climb_mps=0.5, max_accel_mps2=1.0))
    r = env.apply(np.array([10.0, 0.0, -3.0]), np.zeros(3), 5.0, np.empty((0, 3)), DT)
    assert np.hypot(*r.vel_ned_mps[:2]) == pytest.approx(2.0) and r.vel_ned_mps[2] == pytest.approx(-0.5)
    assert "speed" in r.acted
    r = env.apply(np.array([-2.0, 0.0, -0.5]), np.zeros(3), 5.0, np.empty((0, 3)), DT)
    # from (2, 0, -0.5) towards (-2, 0, -0.5): at most 1 m/s^2 * 0.1 s of change
    np.testing.assert_allclose(r.vel_ned_mps, [1.9, 0.0, -0.5], atol=1e-9)
    assert r.acted == ("accel",)


def test_a_command_inside_every_limit_passes_untouched():
    env = SafetyEnvelope(EnvelopeLimits(min_separation_m=2.0, fence=CircleFence((0.0, 0.0), 100.0),
                                        alt_min_m=1.0, alt_max_m=20.0))
    r = env.apply(np.array([1.0, 0.5, 0.0]), np.array([0.0, 0.0, -5.0]), 5.0, np.array([[40.0, 0.0, -5.0]]), DT)
    np.testing.assert_allclose(r.vel_ned_mps, [1.0, 0.5, 0.0])
    assert r.acted == ()


@pytest.mark.parametrize("fence", [CircleFence((0.0, 0.0), 30.0),
                                   PolygonFence(((-30.0, -30.0), (30.0, -30.0), (30.0, 30.0), (-30.0, 30.0)))])
def test_full_speed_at_the_fence_slows_down_and_never_crosses(fence):
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=5.0, max_accel_mps2=3.0, fence=fence))
    track = fly(env, lambda p: [5.0, 1.0, 0.0], [0.0, 0.0, -5.0])
    assert all(fence.inside(p[:2]) for p in track)
    assert all(min(b for b, _ in fence.boundary(p[:2])) > 0.5 for p in track)  # stand-off 1 m
    assert track[-1][0] > 25.0  # it did go most of the way, just not across
    speeds = np.linalg.norm(np.diff(track, axis=0), axis=1) / DT
    assert speeds[-50:].max() < 1.2  # slid along / stopped at the fence, not through it


def test_outside_the_fence_is_sent_back_in():
    fence = CircleFence((0.0, 0.0), 10.0)
    env = SafetyEnvelope(EnvelopeLimits(fence=fence))
    r = env.apply(np.array([2.0, 0.0, 0.0]), np.array([12.0, 0.0, -5.0]), 5.0, np.empty((0, 3)), DT)
    assert r.vel_ned_mps[0] <= -0.99 and "fence" in r.acted
    assert [k for k, _ in env.violations(np.array([12.0, 0.0, -5.0]), 5.0, np.empty((0, 3)))] == ["geofence"]


def test_two_vehicles_flying_head_on_keep_their_separation():
    """Both run the layer, each seeing the other's position two ticks late."""
    limits = EnvelopeLimits(max_speed_mps=3.0, min_separation_m=3.0, separation_buffer_m=1.0)
    envs = [SafetyEnvelope(limits), SafetyEnvelope(limits)]
    pos = [np.array([0.0, 0.0, -5.0]), np.array([30.0, 0.2, -5.0])]
    vel = [np.zeros(3), np.zeros(3)]
    hist = [[p.copy()] * 3 for p in pos]
    closest = math.inf
    for _ in range(300):
        for i in (0, 1):
            me, other = hist[i][-3], hist[1 - i][-3]
            target = np.array([30.0 if i == 0 else 0.0, 0.0, -5.0])  # they swap places
            cmd = envs[i].apply(np.clip(target - me, -3, 3), me, 5.0, other[None, :], DT).vel_ned_mps
            vel[i] += (cmd - vel[i]) * (DT / 0.3)
        for i in (0, 1):
            pos[i] = pos[i] + vel[i] * DT
            hist[i].append(pos[i].copy())
        closest = min(closest, float(np.linalg.norm(pos[0] - pos[1])))
    assert closest >= 3.0


def test_too_close_moves_apart_and_boxed_in_stops():
    env = SafetyEnvelope(EnvelopeLimits(min_separation_m=3.0))
    me = np.array([0.0, 0.0, -5.0])
    r = env.apply(np.array([1.0, 0.0, 0.0]), me, 5.0, np.array([[1.0, 0.0, -5.0]]), DT)
    assert r.vel_ned_mps[0] < -0.4 and "separation" in r.acted
    kinds = [k for k, _ in env.violations(me, 5.0, np.array([[1.0, 0.0, -5.0]]))]
    assert kinds == ["separation"]
    env.reset()
    # neighbours at the kept distance (3 m + 1 m buffer) ahead and on both forward diagonals:
    # no way forward is left
    ring = np.array([[4.0, 0.0, -5.0], [2.83, 2.83, -5.0], [2.83, -2.83, -5.0]])
    r = env.apply(np.array([3.0, 0.0, 0.0]), me, 5.0, ring, DT)
    assert r.vel_ned_mps[0] <= 0.05


def test_altitude_band_limits_climb_and_descent():
    env = SafetyEnvelope(EnvelopeLimits(alt_min_m=2.0, alt_max_m=10.0, max_climb_mps=2.0))
    climb_at_9 = -env.apply(np.array([0.0, 0.0, -2.0]), np.array([0.0, 0.0, -9.0]), 9.0, np.empty((0, 3)), DT).vel_ned_mps[2]
    assert climb_at_9 == pytest.approx(0.5)
    env.reset()
    down_at_2_5 = env.apply(np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0, -2.5]), 2.5, np.empty((0, 3)), DT).vel_ned_mps[2]
    assert down_at_2_5 == pytest.approx(0.25)
    env.reset()
    assert env.apply(np.zeros(3), np.array([0.0, 0.0, -12.0]), 12.0, np.empty((0, 3)), DT).vel_ned_mps[2] > 0.9


def test_slides_past_a_peer_but_waits_behind_one_it_gives_way_to():
    env = SafetyEnvelope(EnvelopeLimits(min_separation_m=3.0, separation_buffer_m=1.0, max_accel_mps2=100.0))
    me = np.array([0.0, 0.0, -5.0])
    side = np.array([4.0, 1.0, 0.0]) / np.hypot(4.0, 1.0)
    ahead = (me + 4.0 * side)[None, :]  # at the kept distance (3 + 1 m), a little to the right
    slid = env.apply(np.array([2.0, 0.0, 0.0]), me, 5.0, ahead, DT, give_way=np.array([False])).vel_ned_mps
    n = ahead[0] / np.linalg.norm(ahead[0])
    assert np.dot(slid, n) <= 1e-9 and np.linalg.norm(slid) > 0.4  # moving on, round it
    env.reset()
    waited = env.apply(np.array([2.0, 0.0, 0.0]), me, 5.0, ahead, DT, give_way=np.array([True])).vel_ned_mps
    assert np.linalg.norm(waited) < 1e-9  # stopped behind it


# --- review findings (issue 16) ------------------------------------------------------------

def test_gps_altitude_bias_does_not_switch_separation_off():
    """A at down -5 m, B at -9 m (4 m of GPS altitude bias), 0.5 m apart horizontally: A's
    command towards B must not close, and the state is a breach. Before: +0.039 m/s closing and
    no violation (the distance was 3-D)."""
    env = SafetyEnvelope(EnvelopeLimits(min_separation_m=3.0))
    a, b = np.array([0.0, 0.0, -5.0]), np.array([0.5, 0.0, -9.0])
    r = env.apply(np.array([1.0, 0.0, 0.0]), a, 5.0, b[None, :], DT)
    assert r.vel_ned_mps[0] < 0.0 and "separation" in r.acted  # pushed apart, not closing
    assert [k for k, _ in env.violations(a, 5.0, b[None, :])] == ["separation"]
    # the horizontal stand-off no longer falls with the bias
    for bias in (0.0, 3.0, 4.0):
        env = SafetyEnvelope(EnvelopeLimits(min_separation_m=3.0))
        c = env.apply(np.array([1.0, 0.0, 0.0]), a, 5.0, np.array([[4.0, 0.0, -5.0 - bias]]), DT).vel_ned_mps
        assert c[0] <= 1e-9, bias  # at keep = 3 + 1 m: no closing at all, whatever the bias


def test_a_nan_command_becomes_a_stop_and_the_next_tick_is_still_acceleration_limited():
    env = SafetyEnvelope(EnvelopeLimits(max_accel_mps2=3.0))
    r = env.apply(np.array([math.nan, 1.0, 0.0]), np.zeros(3), 5.0, np.empty((0, 3)), DT)
    np.testing.assert_array_equal(r.vel_ned_mps, np.zeros(3))
    assert r.acted[0] == "nonfinite"
    r = env.apply(np.array([4.0, 0.0, 0.0]), np.zeros(3), 5.0, np.empty((0, 3)), DT)
    assert r.vel_ned_mps[0] == pytest.approx(0.3)  # from 0, not from NaN: 3 m/s^2 * 0.1 s
    r = env.apply(np.array([math.inf, 0.0, 0.0]), np.zeros(3), 5.0, np.empty((0, 3)), DT)
    assert np.all(np.isfinite(r.vel_ned_mps)) and "nonfinite" in r.acted


def test_the_separation_range_follows_from_speed_gain_and_acceleration():
    limits = EnvelopeLimits(max_speed_mps=5.0, min_separation_m=3.0)
    env = SafetyEnvelope(limits)
    assert env.separation_range_m == pytest.approx(separation_range_for(limits))
    # at the edge of the range the allowed closing speed is no less than the top speed: no step
    normals, caps, _, _ = env._separation_constraints(np.zeros(3), np.array([[env.separation_range_m - 1e-6, 0, 0]]))
    assert caps[0] >= limits.max_speed_mps
    assert SafetyEnvelope(EnvelopeLimits(max_speed_mps=2.0, min_separation_m=3.0)).separation_range_m < env.separation_range_m


def _head_on(limits, speed=5.0, accel=2.5, jerk=5.0, gap0=60.0, delay_ticks=2):
    """Two vehicles flying at each other at `speed`, each answering its setpoint like ArduCopter
    (first order, 2.5 m/s^2, jerk 5 m/s^3) and seen by the other `delay_ticks` late: the
    closest approach (m)."""
    envs = [SafetyEnvelope(limits, 1), SafetyEnvelope(limits, 2)]
    pos = [np.array([0.0, 0.0, -5.0]), np.array([gap0, 0.0, -5.0])]
    vel, acc = [np.zeros(3), np.zeros(3)], [np.zeros(3), np.zeros(3)]
    want = [np.array([speed, 0.0, 0.0]), np.array([-speed, 0.0, 0.0])]
    seen = [[p.copy() for p in pos]] * (delay_ticks + 1)
    closest = math.inf
    for _ in range(400):
        view = seen[-(delay_ticks + 1)]
        for i in (0, 1):
            cmd = envs[i].apply(want[i], view[i], 5.0, view[1 - i][None, :], DT, None, np.array([2 - i])).vel_ned_mps
            a = (cmd - vel[i]) / 0.5
            a *= min(1.0, accel / max(np.linalg.norm(a), 1e-12))
            da = a - acc[i]
            acc[i] = acc[i] + da * min(1.0, jerk * DT / max(np.linalg.norm(da), 1e-12))
            vel[i] = vel[i] + acc[i] * DT
        pos = [p + v * DT for p, v in zip(pos, vel)]
        seen.append([p.copy() for p in pos])
        closest = min(closest, float(np.linalg.norm(pos[1][:2] - pos[0][:2])))
    return closest


def test_a_fast_head_on_keeps_the_minimum_separation():
    """Before: a fixed 15 m range; at its edge the allowed closing speed stepped from 5 to 2.75
    m/s and a head-on at 5 m/s came to 1.5 m here (2.16 m in the review) against 3 m."""
    limits = EnvelopeLimits(max_speed_mps=5.0, min_separation_m=3.0)
    assert _head_on(EnvelopeLimits(max_speed_mps=5.0, min_separation_m=3.0, separation_range_m=15.0)) < 3.0
    assert _head_on(limits) >= 3.0


def test_vehicles_exactly_above_one_another_part_by_sysid():
    limits = EnvelopeLimits(min_separation_m=3.0)
    low, high = SafetyEnvelope(limits, own_id=1), SafetyEnvelope(limits, own_id=2)
    a, b = np.array([0.0, 0.0, -5.0]), np.array([0.0002, 0.0, -8.0])  # 0.2 mm apart horizontally
    va = low.apply(np.zeros(3), a, 5.0, b[None, :], DT, None, np.array([2])).vel_ned_mps
    vb = high.apply(np.zeros(3), b, 8.0, a[None, :], DT, None, np.array([1])).vel_ned_mps
    assert va[0] < -0.1 and vb[0] > 0.1  # opposite ways (before: both [1, 0, 0], together)


def test_reset_seeds_the_acceleration_limit_with_the_measured_velocity():
    env = SafetyEnvelope(EnvelopeLimits(max_accel_mps2=3.0))
    env.reset(np.array([2.0, 0.0, 0.0]))
    r = env.apply(np.array([-2.0, 0.0, 0.0]), np.zeros(3), 5.0, np.empty((0, 3)), DT)
    np.testing.assert_allclose(r.vel_ned_mps, [1.7, 0.0, 0.0])  # before: -2 at once


def test_the_braking_distance_uses_the_vehicle_s_own_deceleration():
    kw = dict(min_separation_m=3.0, max_accel_mps2=6.0, separation_gain_per_s=5.0)  # braking binds, not the gain
    quick = SafetyEnvelope(EnvelopeLimits(**kw))
    sluggish = SafetyEnvelope(EnvelopeLimits(**kw, braking_decel_mps2=1.0))
    other = np.array([[6.0, 0.0, -5.0]])  # 2 m of gap beyond keep = 4 m
    fast = quick.apply(np.array([5.0, 0.0, 0.0]), np.zeros(3), 5.0, other, 1.0).vel_ned_mps[0]
    slow = sluggish.apply(np.array([5.0, 0.0, 0.0]), np.zeros(3), 5.0, other, 1.0).vel_ned_mps[0]
    assert slow < fast and slow == pytest.approx(0.5 * math.sqrt(2 * 1.0 * 2.0))
    assert sluggish.separation_range_m > quick.separation_range_m


def test_a_vehicle_queued_between_a_landed_one_and_a_peer_is_pushed_clear_despite_creep():
    """PX4 SITL: alpha waited behind charlie (landed at the source) with bravo queued behind it.
    Held to bravo's buffer, alpha's push away from charlie was scaled to nothing, and PX4's
    velocity hold let it creep inside min_separation_m of charlie for 5 s. Here each vehicle
    creeps 0.15 m/s towards the source whatever it is told; the push from the landed one must
    win, and the queue must make room behind."""
    limits = EnvelopeLimits(min_separation_m=2.0, separation_buffer_m=2.0, max_speed_mps=3.0,
                            max_accel_mps2=6.0, braking_decel_mps2=0.5)
    landed = np.array([0.0, 0.0, 0.0])
    pos = {"alpha": np.array([0.0, 4.0, -5.0]), "bravo": np.array([0.0, 8.0, -5.0])}
    ids = {"alpha": 1, "bravo": 2}
    envs = {n: SafetyEnvelope(limits, own_id=i) for n, i in ids.items()}
    creep = np.array([0.0, -0.15, 0.0])
    closest = {"alpha-landed": math.inf, "alpha-bravo": math.inf}
    for _ in range(600):  # 60 s
        cmds = {}
        for n, env in envs.items():
            other = "bravo" if n == "alpha" else "alpha"
            neighbours = np.array([landed, pos[other]])
            wanted = np.clip(-pos[n] * np.array([1.0, 1.0, 0.0]), -1.0, 1.0)  # towards the source
            cmds[n] = env.apply(wanted, pos[n], 5.0, neighbours, DT, give_way=np.array([True, False]),
                                neighbour_ids=np.array([3, ids[other]])).vel_ned_mps
        for n in pos:
            pos[n] = pos[n] + (cmds[n] + creep) * DT
        closest["alpha-landed"] = min(closest["alpha-landed"], float(np.hypot(*pos["alpha"][:2])))
        closest["alpha-bravo"] = min(closest["alpha-bravo"], float(np.hypot(*(pos["alpha"] - pos["bravo"])[:2])))
    assert min(closest.values()) >= 2.0, closest


def test_the_stopping_distance_counts_the_vehicle_s_response_time():
    """PX4 SIH answers a velocity step with a 1.4 s time constant: braked on sqrt(2 a b) alone
    it overshot a fence by 0.01 m; counting v T on top, it stops inside."""
    limits = EnvelopeLimits(max_speed_mps=3.0, max_accel_mps2=6.0, braking_decel_mps2=0.5,
                            response_time_s=1.4, fence_standoff_m=1.0,
                            fence=CircleFence(np.array([0.0, 0.0]), 12.0))
    # at 3 m/s from the centre, the position seen 0.3 s late
    track = fly(SafetyEnvelope(limits), lambda p: [3.0, 0.0, 0.0], [0.0, 0.0, -5.0], steps=300, lag_s=1.4,
                delay_ticks=3)
    assert float(np.max(np.hypot(track[:, 0], track[:, 1]))) < 12.0
    # v (T + s / 2a) <= b at the flying speed s
    caps = SafetyEnvelope(EnvelopeLimits(braking_decel_mps2=0.5, response_time_s=1.0, fence_gain_per_s=100.0,
                                         fence=limits.fence)).fence_caps(np.array([4.0]), 1.0)
    assert caps[0] == pytest.approx(1.5)  # 3 m of room (4 m less the stand-off) / (1 s + 1 m/s / (2 * 0.5 m/s^2))


# --- review findings (issue 23) ------------------------------------------------------------

@pytest.mark.parametrize("crowd", [1, 3, 20])
def test_a_crowd_to_give_way_to_pushes_no_faster_than_one_neighbour(crowd):
    """Finding 5: each neighbour given way to added its push after the speed and acceleration
    limits: with max_speed 2, 3 of them gave [0, -1.5, 0] in one tick and 20 gave 10 m/s."""
    limits = EnvelopeLimits(max_speed_mps=2.0, max_accel_mps2=1.0, min_separation_m=2.0,
                            fence=CircleFence((0.0, 0.0), 50.0))
    env = SafetyEnvelope(limits, own_id=1)
    env.reset(np.zeros(3))
    others = np.array([[0.0, 1.5 + 0.01 * j, -5.0] for j in range(crowd)])
    v = env.apply(np.zeros(3), np.array([0.0, 0.0, -5.0]), 5.0, others, DT, give_way=np.ones(crowd, bool),
                  neighbour_ids=np.arange(2, 2 + crowd)).vel_ned_mps
    one = SafetyEnvelope(limits, own_id=1)
    one.reset(np.zeros(3))
    single = one.apply(np.zeros(3), np.array([0.0, 0.0, -5.0]), 5.0, others[:1], DT, give_way=np.ones(1, bool),
                       neighbour_ids=np.array([2])).vel_ned_mps
    assert np.hypot(*v[:2]) <= np.hypot(*single[:2]) + 1e-9 <= limits.max_speed_mps
    assert v[1] < 0  # still away from them


def test_outside_the_fence_the_way_back_is_straight_in_not_along_the_edge():
    """Finding 6: outside, the nearest edge's normal alone capped the speed outward and kept the
    speed along the edge."""
    fence = PolygonFence(((0.0, 0.0), (-100.0, -26.8), (-100.0, 26.8)))  # a 30-degree corner at the origin
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=3.0, fence=fence))
    pos = np.array([-10.0, 3.5, -5.0])  # 0.8 m outside the east edge
    assert not fence.inside(pos[:2])
    v = env.apply(np.array([3.0, 0.0, 0.0]), pos, 5.0, np.empty((0, 3)), DT).vel_ned_mps
    e = fence.edges(pos[:2])
    inward = e.towards[int(np.argmin(e.distance_m))]
    assert v[:2] @ inward == pytest.approx(np.hypot(*v[:2])) and np.hypot(*v[:2]) >= 1.0  # straight in


# ------------------------------------------------------------------ the site map's walls
def test_full_speed_into_a_wall_stops_short_of_its_clearance_and_never_crosses():
    walls = Walls(((20.0, -10.0, 20.0, 10.0),))  # across the way north
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=5.0, max_accel_mps2=3.0, walls=walls, wall_clearance_m=1.5))
    track = fly(env, lambda p: [5.0, 0.0, 0.0], [0.0, 0.0, -5.0])
    assert not any(walls.crossed(a[:2], b[:2]) for a, b in zip(track[:-1], track[1:]))
    assert min(walls.clearance_m(p[:2]) for p in track) > 1.5  # never within the clearance
    assert track[-1][0] > 17.0  # it did go most of the way, to about the stand-off beyond (1 m)


def test_an_oblique_command_into_a_wall_slides_along_it_and_round_its_end():
    walls = Walls(((20.0, -10.0, 20.0, 10.0),))
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=3.0, max_accel_mps2=3.0, walls=walls))
    track = fly(env, lambda p: [2.0, 1.0, 0.0], [0.0, 0.0, -5.0], steps=600)
    assert not any(walls.crossed(a[:2], b[:2]) for a, b in zip(track[:-1], track[1:]))
    assert track[-1][0] > 25.0 and track[-1][1] > 10.0  # along it, round its east end, and on north
    r = env.apply(np.array([2.0, 1.0, 0.0]), np.array([18.5, 0.0, -5.0]), 5.0, np.empty((0, 3)), DT)
    assert "walls" in r.acted


def test_each_barrier_is_named_only_when_its_law_bound_the_command():
    """In the corner a wall makes with the fence's side, a command into the side only: 'fence'
    (the reviewer's case: both were named whenever a wall was near)."""
    fence = PolygonFence(((-10.0, -5.0), (10.0, -5.0), (10.0, 35.0), (-10.0, 35.0)))
    walls = Walls(((-10.0, 12.0, 2.0, 12.0),))
    env = SafetyEnvelope(EnvelopeLimits(fence=fence, walls=walls))
    assert env.apply(np.array([-1.0, 0.0, 0.0]), np.array([-8.5, 15.0, -5.0]), 5.0, np.empty((0, 3)), DT).acted \
        == ("fence",)
    env.reset()
    assert env.apply(np.array([0.0, -1.0, 0.0]), np.array([-5.0, 15.0, -5.0]), 5.0, np.empty((0, 3)), DT).acted \
        == ("walls",)


def test_a_push_off_the_fence_keeps_a_near_wall_s_law():
    """The reviewer's case: the fence's stand-off pushes the vehicle south, towards a wall at 45
    degrees 2.35 m off whose law the wanted speed did not reach; the fallback solve at the top
    speed left it out (0.247 m/s towards it against 0.175 allowed)."""
    fence = PolygonFence(((-30.0, -30.0), (10.0, -30.0), (10.0, 30.0), (-30.0, 30.0)))
    here = np.array([9.6, 0.0])
    u = np.array([-1.0, -1.0]) / np.sqrt(2.0)  # from here to the wall's nearest point
    foot, along = here + 2.35 * u, np.array([1.0, -1.0]) / np.sqrt(2.0)
    walls = Walls(((*(foot - 5.0 * along), *(foot + 5.0 * along)),))
    limits = EnvelopeLimits(max_speed_mps=5.0, fence=fence, walls=walls)
    env = SafetyEnvelope(limits)
    v = env.apply(np.array([-0.1, 0.05, 0.0]), np.array([*here, -5.0]), 5.0, np.empty((0, 3)), DT).vel_ned_mps
    e = walls.edges(here)
    speed = float(np.hypot(*v[:2]))
    assert float(e.towards[0] @ v[:2]) <= env.fence_caps(e.distance_m - limits.wall_clearance_m, speed)[0] + 1e-6


def test_outside_the_fence_the_way_back_in_keeps_the_walls_and_never_goes_further_out():
    fence = PolygonFence(((-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)))
    walls = Walls(((9.0, -10.0, 9.0, 10.0),))  # a wall along the fence's north side, 1 m in
    env = SafetyEnvelope(EnvelopeLimits(fence=fence, walls=walls))
    v = env.apply(np.array([1.0, 0.0, 0.0]), np.array([10.5, 0.0, -5.0]), 5.0, np.empty((0, 3)), DT).vel_ned_mps
    # not further out (5889be9 sent it out at 0.25 m/s); not in either, where every way in is
    # into the wall's stand-off: the strip between them cannot be flown (docs/safety.md)
    assert abs(v[0]) <= 1e-9
    # with room for it, straight back in
    walls = Walls(((5.0, -10.0, 5.0, 10.0),))
    env = SafetyEnvelope(EnvelopeLimits(fence=fence, walls=walls))
    v = env.apply(np.array([1.0, 0.0, 0.0]), np.array([10.5, 0.0, -5.0]), 5.0, np.empty((0, 3)), DT).vel_ned_mps
    assert v[0] <= -0.99


def test_a_wall_s_push_at_a_hover_keeps_the_fence_s_law():
    """The second review's case: at the fence's stand-off, hovering, a wall 1.05 m off at 45
    degrees pushes it off; solved at the top speed without the fence's edges, the push went
    0.336 m/s towards the fence where its law allows none."""
    fence = PolygonFence(((-30.0, -30.0), (30.0, -30.0), (30.0, 10.0), (-30.0, 10.0)))  # an edge at e = 10
    here = np.array([0.0, 9.0])
    u = np.array([-1.0, -1.0]) / np.sqrt(2.0)
    foot, along = here + 1.05 * u, np.array([1.0, -1.0]) / np.sqrt(2.0)
    walls = Walls(((*(foot - 5.0 * along), *(foot + 5.0 * along)),))
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=3.0, fence=fence, walls=walls))
    v = env.apply(np.zeros(3), np.array([*here, -5.0]), 5.0, np.empty((0, 3)), DT).vel_ned_mps
    assert v[1] <= 1e-6  # not towards the fence's east edge, whose stand-off it stands at
    assert float(walls.edges(here).towards[0] @ v[:2]) < 0  # off the wall


def test_within_the_stand_off_beyond_a_wall_s_clearance_is_pushed_off_and_inside_it_is_a_breach():
    walls = Walls(((0.0, -10.0, 0.0, 10.0),))
    env = SafetyEnvelope(EnvelopeLimits(walls=walls, wall_clearance_m=2.0))  # and the stand-off, 1 m
    for north in (2.5, 0.4):
        r = env.apply(np.zeros(3), np.array([north, 0.0, -5.0]), 5.0, np.empty((0, 3)), DT)
        assert r.vel_ned_mps[0] > 0.2 and r.acted == ("walls",)  # away from it, north
    assert env.violations(np.array([2.5, 0.0, -5.0]), 5.0, np.empty((0, 3))) == []
    assert [k for k, _ in env.violations(np.array([1.9, 0.0, -5.0]), 5.0, np.empty((0, 3)))] == ["wall"]


def test_a_fence_and_a_wall_hold_at_once_in_the_corner_they_make():
    fence = PolygonFence(((-30.0, -30.0), (30.0, -30.0), (30.0, 30.0), (-30.0, 30.0)))
    walls = Walls(((0.0, -30.0, 0.0, 10.0),))  # from the fence's south-west side, half across
    env = SafetyEnvelope(EnvelopeLimits(max_speed_mps=5.0, max_accel_mps2=3.0, fence=fence, walls=walls))
    track = fly(env, lambda p: [2.0, -4.0, 0.0], [-10.0, 0.0, -5.0])  # towards the corner at (0, -30)
    assert all(fence.inside(p[:2]) for p in track)
    assert not any(walls.crossed(a[:2], b[:2]) for a, b in zip(track[:-1], track[1:]))
    assert min(walls.clearance_m(p[:2]) for p in track) > 1.0  # the default clearance

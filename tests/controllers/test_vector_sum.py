import numpy as np
import pytest

from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.sensors.simulated_array import SimulatedSensorArray
from gasswarm.controllers.stopping import StoppingRule, UntilStoppingRule
from gasswarm.controllers.vector_sum import GeometryError, VectorSumController, check_geometry, vector_sum
from gasswarm.fields.plumes import GaussianPlume, SqrtDistancePlume
from tests.helpers import state_at

SQRT3 = np.sqrt(3.0)
TRIANGLE = np.array([[1.0, 0.0], [-0.5, SQRT3 / 2], [-0.5, -SQRT3 / 2]])


@pytest.mark.parametrize("basis, values, expected", [
    (np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], float), [3, 2, 1, 2], [2.0, 0.0]),
    (TRIANGLE, [4, 1, 1], [3.0, 0.0]),
    (TRIANGLE, [0, 6, 0], [-3.0, 3 * SQRT3]),
    (TRIANGLE, [7, 7, 7], [0.0, 0.0]),
])
def test_eq1_hand_checked(basis, values, expected):
    np.testing.assert_allclose(vector_sum(np.array(values, float), basis), expected, atol=1e-12)


def test_centred_form_is_eq1_for_balanced_geometry():
    rng = np.random.default_rng(0)
    for n in (3, 5, 8, 30):
        basis = SensorGeometry.ring(n, rng.uniform(0.1, 1.0), rng.uniform(0, 360)).positions_body_m
        s = rng.uniform(100, 1000, n)
        literal = (s[:, None] * basis).sum(axis=0)  # Eq. 1 as printed
        np.testing.assert_allclose(vector_sum(s, basis), literal, atol=1e-9)


def test_vector_sum_is_batched():
    s = np.array([[4, 1, 1], [0, 6, 0]], float)
    np.testing.assert_allclose(vector_sum(s, np.broadcast_to(TRIANGLE, (2, 3, 2))), [[3, 0], [-3, 3 * SQRT3]])


def test_unbalanced_geometry_is_rejected_unless_allowed():
    g = SensorGeometry([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    with pytest.raises(GeometryError, match=r"sum to \(0.000, 1.000\).*allow_unbalanced_geometry"):
        VectorSumController(g)
    VectorSumController(g, allow_unbalanced=True)


def test_fewer_than_three_sensors_is_rejected():
    with pytest.raises(GeometryError, match="at least 3"):
        check_geometry(SensorGeometry([[1.0, 0.0], [-1.0, 0.0]]))


def test_the_speed_is_the_cruise_speed_along_the_unit_heading():
    """M is normalised: speed_mps is the speed, whatever |M| (far out, hovering: nothing slows it)."""
    g = SensorGeometry.ring(6, 0.25)
    arr = SimulatedSensorArray(g, SqrtDistancePlume())
    for speed in (1.5, 2.0, 5.0):
        ctl = VectorSumController(g, speed_mps=speed)
        cmd = ctl.decide(arr.read(state_at(30, 0), 0), state_at(30, 0))
        assert cmd.speed_mps == pytest.approx(speed)
        np.testing.assert_allclose(np.array(cmd.vel_ne_mps) / cmd.speed_mps, [-1.0, 0.0], atol=1e-6)


def test_heading_is_in_ned_whatever_the_yaw():
    g = SensorGeometry.ring(3, 0.3)
    arr = SimulatedSensorArray(g, SqrtDistancePlume(source_ne_m=(0, 0)))
    ctl = VectorSumController(g)
    for yaw in (0.0, 0.7, np.pi / 2, 3.0):
        s = state_at(0.0, 20.0, yaw_rad=yaw)  # source due west
        cmd = ctl.decide(arr.read(s, 0), s)
        # a 3-sensor ring aliases the field's curvature into the heading: error O(r / d), here < 0.5 deg
        np.testing.assert_allclose(np.array(cmd.vel_ne_mps) / cmd.speed_mps, [0.0, -1.0], atol=np.radians(0.5))


def test_holds_with_too_few_valid_sensors_or_no_gradient():
    g = SensorGeometry.ring(4, 0.3)
    ctl = VectorSumController(g)
    few = SensorFrame(0.0, np.ones(4), np.array([5.0, 1.0, 1.0, 1.0]), [True, True, False, False], g)
    cmd = ctl.decide(few, state_at(0, 0))
    assert cmd.hold and not cmd.done and "2 valid sensors" in cmd.reason
    flat = SensorFrame(0.0, np.ones(4), np.full(4, 3.0), np.ones(4, bool), g)
    assert ctl.decide(flat, state_at(0, 0)).hold
    # one sensor out of four: the three left still give a heading, without bias from their level
    three = SensorFrame(0.0, np.ones(4), np.array([500.0, 500.0, 500.0, 0.0]), [True, True, True, False], g)
    assert ctl.decide(three, state_at(0, 0)).hold


def test_stopping_rule_ends_the_search_and_stays_ended():
    g = SensorGeometry.ring(6, 0.25)
    ctl = UntilStoppingRule(VectorSumController(g), StoppingRule(threshold=900.0, confirm_ticks=2))
    arr = SimulatedSensorArray(g, SqrtDistancePlume())
    near = state_at(1.0, 0.0)
    assert not ctl.decide(arr.read(near, 0), near).done
    done = ctl.decide(arr.read(near, 1), near)
    assert done.done and done.hold and done.outcome == "source_found"
    far = state_at(40.0, 0.0)
    assert ctl.decide(arr.read(far, 2), far).done
    ctl.reset()
    assert not ctl.decide(arr.read(far, 3), far).done


def fly_kinematic(ctl, arr, start, steps=80, step_m=1.0):
    pos = np.array(start, float)
    path = [pos.copy()]
    for k in range(steps):
        s = state_at(*pos)
        cmd = ctl.decide(arr.read(s, float(k)), s)
        if cmd.hold:
            break
        pos = pos + step_m * np.array(cmd.vel_ne_mps) / cmd.speed_mps
        path.append(pos.copy())
    return np.array(path)


@pytest.mark.parametrize("n", [3, 4, 6, 10])
def test_noise_free_flight_is_a_straight_line_to_the_source(n):
    """Paper Sect. 4.1: without noise, >= 3 sensors fly the straight line to the source.

    Not exactly: a ring of N sensors aliases the field's higher harmonics into the heading
    (error O((r/d)^(N-2))), so a 3-sensor ring strays ~4 cm over 50 m. Within 0.1 m here.
    """
    g = SensorGeometry.ring(n, 0.3, phase_deg=17.0)
    plume = SqrtDistancePlume()
    start = 50.0 * np.array([np.cos(np.radians(30)), np.sin(np.radians(30))])
    path = fly_kinematic(VectorSumController(g), SimulatedSensorArray(g, plume), start, steps=49)
    direction = -start / np.linalg.norm(start)
    rel = path - start
    perpendicular = rel[:, 0] * direction[1] - rel[:, 1] * direction[0]
    assert np.max(np.abs(perpendicular)) < 0.1
    assert np.linalg.norm(path[-1]) < 1.0 + 1e-3


def test_converges_on_a_gaussian_plume_from_off_axis():
    g = SensorGeometry.ring(6, 0.25)
    plume = GaussianPlume()
    ctl = UntilStoppingRule(VectorSumController(g), StoppingRule(threshold=230.0))
    path = fly_kinematic(ctl, SimulatedSensorArray(g, plume), (5.0, 30.0), steps=400, step_m=0.2)
    assert np.linalg.norm(path[-1]) < 1.5


# --- degraded sensing (issue 11) and the lag-aware law (issue 10) ---------------------------

def _linear_field_values(geometry, bearing_deg, slope=10.0, level=100.0):
    d = np.array([np.cos(np.radians(bearing_deg)), np.sin(np.radians(bearing_deg))])
    return level + slope * geometry.positions_body_m @ d


def _subsets(n):
    import itertools

    for k in range(3, n + 1):
        yield from itertools.combinations(range(n), k)


@pytest.mark.parametrize("count,radius", [(6, 0.25), (3, 0.25), (8, 0.3), (4, 0.2)])
def test_heading_from_any_valid_subset_of_the_ring_is_true_in_a_linear_field(count, radius):
    """Every subset of >= 3 sensors not in a line: the heading within 2 deg of the field's
    (the mean-subtracted sum gave 70.9 deg for 60 with sensor 3 of 6 out)."""
    g = SensorGeometry.ring(count, radius)
    values = _linear_field_values(g, 60.0)
    ctl = VectorSumController(g, lead_s=0.0)
    for subset in _subsets(count):
        valid = np.zeros(count, dtype=bool)
        valid[list(subset)] = True
        frame = SensorFrame(time_s=0.0, raw=values, values=values, valid=valid, geometry=g)
        cmd = ctl.decide(frame, state_at(10.0, 10.0))
        if cmd.hold:  # only for sensors in a line (3 of a 4-ring, opposite pairs plus one are not)
            assert "line" in cmd.reason, subset
            continue
        heading = np.degrees(np.arctan2(cmd.vel_ne_mps[1], cmd.vel_ne_mps[0]))
        assert abs(heading - 60.0) <= 2.0, (subset, heading)


def test_with_every_sensor_valid_the_fit_is_eq1_exactly():
    from gasswarm.controllers.vector_sum import masked_vector_sum

    g = SensorGeometry.ring(6, 0.25, phase_deg=11.0)
    rng = np.random.default_rng(3)
    values = rng.uniform(0, 50, size=(20, 6))
    m, count = masked_vector_sum(values, np.ones((20, 6), dtype=bool), np.broadcast_to(g.positions_body_m, (20, 6, 2)))
    np.testing.assert_allclose(m, vector_sum(values, g.positions_body_m), atol=1e-9)
    assert np.all(count == 6)


def test_without_a_heading_it_holds():
    g = SensorGeometry.ring(6, 0.25)
    values = _linear_field_values(g, 0.0)
    frame = SensorFrame(time_s=0.0, raw=values, values=values, valid=np.ones(6, dtype=bool), geometry=g)
    cmd = VectorSumController(g).decide(frame, state_at(0.0, 0.0, yaw_rad=float("nan")))
    assert cmd.hold and "heading" in cmd.reason


def _fly_lagging(ctl, start, steps=900, dt=0.1):
    """A vehicle answering its velocity setpoint like ArduCopter SITL (the mock's calibrated
    response) in the demo's Gaussian plume; returns (path length, final distance)."""
    from gasswarm.core.vehicle_state import VehicleState
    from gasswarm.autopilots.dynamics import MultirotorDynamics
    from gasswarm.core.response import ARDUCOPTER_SITL

    g = SensorGeometry.ring(6, 0.25)
    arr = SimulatedSensorArray(g, GaussianPlume(), noise_sigma=0.02, rng=np.random.default_rng(1))
    dyn = MultirotorDynamics.responding_like(ARDUCOPTER_SITL)
    dyn.pos_ned_m = np.array([start[0], start[1], -5.0])
    path = 0.0
    for k in range(steps):
        s = VehicleState(k * dt, dyn.pos_ned_m.copy(), dyn.vel_ned_mps.copy(), 5.0, 0.0, True, "GUIDED")
        cmd = ctl.decide(arr.read(s, k * dt), s)
        if cmd.done:
            break
        before = dyn.pos_ned_m.copy()
        for _ in range(5):
            dyn.step(np.array([*cmd.vel_ne_mps, 0.0]), dt / 5)
        path += float(np.linalg.norm(dyn.pos_ned_m[:2] - before[:2]))
    return path, float(np.linalg.norm(dyn.pos_ned_m[:2]))


LAGGING_STARTS = [(-6.0, 35.0), (6.0, 30.0), (-3.0, 25.0), (8.0, 40.0), (0.0, 30.0), (-10.0, 32.0)]


def test_looking_ahead_flies_straight_where_eq1_weaves_behind_a_lagging_autopilot():
    """Over six starts downwind (one start's efficiency moves by +-0.1 with small changes: the
    weave is chaotic), the live law flies far straighter than Eq. 1 behind ArduCopter's response."""
    g = SensorGeometry.ring(6, 0.25)
    stop = lambda: StoppingRule(threshold=230.0, confirm_ticks=3)  # noqa: E731
    eff_eq1, eff_ahead, finals = [], [], []
    for start in LAGGING_STARTS:
        straight = float(np.hypot(*start))
        eq1 = UntilStoppingRule(VectorSumController(g, 2.0, lead_s=0.0, turn_speed_frac=1.0, scale_time_s=0.0), stop())
        path_eq1, _ = _fly_lagging(eq1, start)
        path_ahead, final = _fly_lagging(UntilStoppingRule(VectorSumController(g, 2.0), stop()), start)
        eff_eq1.append(straight / path_eq1)
        eff_ahead.append(straight / path_ahead)
        finals.append(final)
    assert np.mean(eff_eq1) < 0.65  # the weave (0.53-0.70 on SITL)
    assert np.mean(eff_ahead) > max(0.78, np.mean(eff_eq1) + 0.15)
    assert max(finals) < 2.0


def test_all_valid_fast_path_equals_the_least_squares_fit():
    """masked_vector_sum's shortcut for a fully valid array is the fit it replaces, collinear
    arrays (M = 0) included, for shared and per-robot bases."""
    from gasswarm.controllers.vector_sum import _fitted_vector_sum, masked_vector_sum

    rng = np.random.default_rng(3)
    values = rng.normal(size=(40, 3, 6))
    line = np.stack([np.linspace(-1, 1, 6), np.zeros(6)], -1)
    shared = rng.normal(size=(6, 2))
    for basis in (rng.normal(size=(40, 3, 6, 2)), shared, np.broadcast_to(shared, (40, 3, 6, 2)), line):
        valid = np.ones(values.shape, bool)
        fast, count = masked_vector_sum(values, valid, basis)
        fitted, count_fit = _fitted_vector_sum(values, valid, np.asarray(basis, float))
        np.testing.assert_allclose(fast, fitted, atol=1e-9)
        np.testing.assert_array_equal(count, count_fit)
    assert not masked_vector_sum(values, np.ones(values.shape, bool), line)[0].any()

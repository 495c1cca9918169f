import numpy as np
import pytest

from gasswarm.core.calibration import Eq2Calibration
from gasswarm.core.response import ARDUCOPTER_SITL, PX4_SIH
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.controllers.source_estimator import SourceEstimatorController
from gasswarm.controllers.vector_sum import VectorSumController
from gasswarm.batchsim.rollout import rollout
from gasswarm.batchsim.simulator import BatchSimulator
from gasswarm.batchsim.loop_simulator import LoopSimulator, loop_rollout
from gasswarm.fields.plumes import SqrtDistancePlume
from gasswarm.batchsim.layouts import random_layout


def sim_with(cls, start, obstacles=None, **kw):
    kw.setdefault("robot_radius_m", 0.5)
    return cls(SqrtDistancePlume(), np.array(start, float), SensorGeometry.ring(4, 0.2).positions_body_m, obstacles, **kw)


def test_obstacle_collision_cancels_the_move_and_flags_it():
    sim = sim_with(BatchSimulator, [[[10.0, 0.0], [10.0, 10.0]]], obstacles=[[[8.0, 0.0, 1.0]]])
    res = sim.step(np.array([[[-1.0, 0.0], [-1.0, 0.0]]]))
    # robot 0 would stop at 9.0 with its edge 0.5 m inside the obstacle (radius 1 at 8.0): cancelled
    assert res.collided.tolist() == [[True, False]] and res.hit_obstacle.tolist() == [[True, False]]
    np.testing.assert_allclose(sim.pos, [[[10.0, 0.0], [9.0, 10.0]]])


def test_robot_robot_collision_cancels_both_head_on_moves():
    sim = sim_with(BatchSimulator, [[[0.0, 0.0], [0.0, 2.2], [0.0, 10.0]]])
    res = sim.step(np.array([[[0.0, 0.7], [0.0, -0.7], [0.0, 1.0]]]))  # would end 0.8 m apart, < 2 r
    assert res.hit_robot.tolist() == [[True, True, False]]
    np.testing.assert_allclose(sim.pos[0, :2], [[0.0, 0.0], [0.0, 2.2]])
    np.testing.assert_allclose(sim.pos[0, 2], [0.0, 11.0])


def test_no_overlap_is_ever_created():
    rng = np.random.default_rng(1)
    grid = np.stack(np.meshgrid(np.arange(4) * 1.2, np.arange(4) * 1.2), -1).reshape(1, 16, 2)
    sim = sim_with(BatchSimulator, np.repeat(grid, 10, axis=0))
    for _ in range(50):
        sim.step(rng.normal(0, 0.8, (10, 16, 2)))
        d = np.linalg.norm(sim.pos[:, :, None] - sim.pos[:, None], axis=-1) + np.eye(16) * 99
        assert d.min() >= 1.0


def test_leaving_the_map_is_a_collision():
    sim = sim_with(BatchSimulator, [[[1.0, 25.0]]], map_bounds_m=(0.0, 50.0, 0.0, 50.0))
    assert sim.step(np.array([[[-1.0, 0.0]]])).left_map.all()
    np.testing.assert_allclose(sim.pos, [[[1.0, 25.0]]])


def test_ranging_gives_distance_and_bearing_of_the_nearest_surface():
    sim = sim_with(BatchSimulator, [[[0.0, 0.0], [0.0, 3.0]]], obstacles=[[[-2.0, 0.0, 0.5], [0.0, 0.0, 0.0]]],
                   ranging_max_m=5.0)
    d_min, theta = sim.ranging()
    # robot 0: obstacle surface 2 - 0.5 - 0.5 = 1.0 m due south; robot 1 at 3 - 1.0 = 2.0 m
    assert d_min[0, 0] == pytest.approx(1.0) and theta[0, 0] == pytest.approx(np.pi)
    # robot 1: robot 0's surface 3 - 2 * 0.5 = 2.0 m due west
    assert d_min[0, 1] == pytest.approx(2.0) and theta[0, 1] == pytest.approx(-np.pi / 2)
    far = sim_with(BatchSimulator, [[[0.0, 0.0]]], ranging_max_m=5.0)
    assert far.ranging()[0][0, 0] == 5.0 and far.ranging()[1][0, 0] == 0.0


def test_per_episode_source_offsets():
    sim = BatchSimulator(SqrtDistancePlume(), np.zeros((2, 1, 2)), SensorGeometry.ring(3, 0.1).positions_body_m,
                         source_offsets_ne_m=np.array([[10.0, 0.0], [0.0, -5.0]]))
    np.testing.assert_allclose(sim.distance_to_source()[:, 0], [10.0, 5.0])
    np.testing.assert_allclose(sim.source_ne_m, [[10.0, 0.0], [0.0, -5.0]])


def world(cls, seed, layout, **kw):
    rng = np.random.default_rng(seed)
    start = rng.uniform(-30, 30, (4, 3, 2)) + np.array([0.0, 3.0]) * np.arange(3)[None, :, None]
    obstacles = np.concatenate([rng.uniform(-25, 25, (4, 6, 2)), rng.uniform(0.5, 2.0, (4, 6, 1))], axis=-1)
    keep = np.linalg.norm(obstacles[:, None, :, :2] - start[:, :, None], axis=-1).min(axis=1) > obstacles[..., 2] + 1.0
    obstacles[..., 2] *= keep  # radius 0: no obstacle where it would overlap a start
    return cls(SqrtDistancePlume(), start, layout, obstacles, robot_radius_m=0.3, noise_sigma=2.0,
               rng=np.random.default_rng(seed + 1), **kw)


EQ1 = {"lead_s": 0.0, "turn_speed_frac": 1.0, "scale_time_s": 0.0}


@pytest.mark.parametrize("make, response, dt_s", [("vector_sum: Eq. 1", None, 1.0),
                                                  ("vector_sum: live law", ARDUCOPTER_SITL, 0.25),
                                                  ("vector_sum: live law", PX4_SIH, 0.5),
                                                  ("source_estimator", None, 1.0)])
def test_batch_and_per_robot_loop_agree_on_the_same_seeds(make, response, dt_s):
    """One controller driven by the loop (a controller object per robot, decide()) and by the
    batch (one for all, decide_batch()): identical tracks, the live law behind an autopilot's
    response included."""
    layout = SensorGeometry.ring(6, 0.3).positions_body_m
    batch = world(BatchSimulator, 5, layout, response=response, dt_s=dt_s)
    loop = world(LoopSimulator, 5, layout, response=response, dt_s=dt_s)

    def controller():
        if make.startswith("vector_sum"):
            ctl = VectorSumController(SensorGeometry(layout), speed_mps=1.0, **(EQ1 if response is None else {}))
        else:
            ctl = SourceEstimatorController(Eq2Calibration(), speed_mps=1.0)
        ctl.first_dt_s = dt_s  # the loop's first tick is as long as the batch's
        return ctl

    steps = int(40 / dt_s)
    traj_batch = rollout(batch, controller(), steps, record=True).trajectory
    traj_loop = loop_rollout(loop, [[controller() for _ in range(3)] for _ in range(4)], steps)
    np.testing.assert_allclose(traj_batch, traj_loop, rtol=0, atol=1e-9)
    np.testing.assert_allclose(batch.ranging()[0], loop.ranging()[0], atol=1e-12)
    np.testing.assert_allclose(batch.ranging()[1], loop.ranging()[1], atol=1e-12)
    assert np.ptp(traj_batch[..., 0]) > 1.0  # they flew


def test_the_response_makes_the_robots_answer_late_and_the_live_law_uses_it():
    """With ArduCopter's response a robot commanded from rest has moved less than vel x dt after
    one tick, and the velocity the controller sees is the response's."""
    layout = SensorGeometry.ring(6, 0.3).positions_body_m
    sim = BatchSimulator(SqrtDistancePlume(), np.array([[[20.0, 0.0]]]), layout, dt_s=0.5, response=ARDUCOPTER_SITL)
    sim.step(np.array([[[-2.0, 0.0]]]))
    moved = 20.0 - sim.pos[0, 0, 0]
    assert 0.0 < moved < 0.5 * 2.0 * 0.5  # less than half of what an ideal robot flies
    assert -2.0 < sim.vel[0, 0, 0] < 0.0
    ideal = BatchSimulator(SqrtDistancePlume(), np.array([[[20.0, 0.0]]]), layout, dt_s=0.5)
    ideal.step(np.array([[[-2.0, 0.0]]]))
    assert ideal.pos[0, 0, 0] == pytest.approx(19.0)


def test_random_layouts_per_robot_are_supported_by_both():
    rng = np.random.default_rng(3)
    layout = random_layout((2, 2), 5, 0.3, rng)
    assert layout.shape == (2, 2, 5, 2)
    np.testing.assert_allclose(np.linalg.norm(layout, axis=-1), 0.3)
    start = np.array([[[20.0, 0.0], [0.0, 20.0]], [[-20.0, 0.0], [0.0, -20.0]]])
    a = BatchSimulator(SqrtDistancePlume(), start, layout, rng=np.random.default_rng(1), noise_sigma=1.0)
    b = LoopSimulator(SqrtDistancePlume(), start, layout, rng=np.random.default_rng(1), noise_sigma=1.0)
    np.testing.assert_allclose(a.sense(), b.sense())


def test_blocks_of_episodes_give_what_one_pass_gives(monkeypatch):
    """Ranging and the collision checks run in blocks of episodes (for the cache): any block
    size gives the same results, the last block short included."""
    import gasswarm.batchsim.simulator as batch_sim

    layout = SensorGeometry.ring(6, 0.3).positions_body_m
    results = []
    for block in (10_000, 3):
        monkeypatch.setattr(batch_sim, "BLOCK_ENVS", block)
        rng = np.random.default_rng(8)
        start = rng.uniform(0, 20, (10, 5, 2))
        obstacles = np.concatenate([rng.uniform(0, 20, (10, 4, 2)), rng.uniform(0.0, 1.5, (10, 4, 1))], axis=-1)
        sim = BatchSimulator(SqrtDistancePlume(), start, layout, obstacles, robot_radius_m=0.3,
                             map_bounds_m=(0.0, 20.0, 0.0, 20.0), rng=np.random.default_rng(1), ranging_walls=True)
        sim.present[2, 1] = False
        out = []
        for _ in range(15):
            out += list(sim.ranging())
            res = sim.step(rng.uniform(-1.5, 1.5, start.shape))
            out += [res.hit_obstacle, res.hit_robot, sim.pos.copy()]
        results.append(out)
    assert any(r.any() for r in results[0][3::5]) and any(r.any() for r in results[0][2::5])  # hits happened
    for a, b in zip(*results):
        np.testing.assert_array_equal(a, b)

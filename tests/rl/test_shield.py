import numpy as np
import pytest

from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.core.rotation import ring_directions
from gasswarm.rl.shield import safe_moves
from gasswarm.batchsim.simulator import BatchSimulator
from gasswarm.rl.world import GasWorld, WorldConfig
from gasswarm.fields.plumes import SqrtDistancePlume


MOVES = ring_directions(36)


def sim_at(starts, obstacles=None, bounds=(0.0, 50.0, 0.0, 50.0)):
    return BatchSimulator(SqrtDistancePlume(), np.asarray(starts, float), SensorGeometry.ring(6, 0.5).positions_body_m,
                          None if obstacles is None else np.asarray(obstacles, float), robot_radius_m=0.5,
                          map_bounds_m=bounds)


def test_moves_into_an_obstacle_or_off_the_map_are_forbidden():
    sim = sim_at([[[10.0, 10.0]]], obstacles=[[[12.9, 10.0, 2.0]]])  # gap 0.4 m north
    ok = safe_moves(sim, MOVES)[0, 0]
    assert not ok[0] and ok[18]  # north into it: no; south: yes
    edge = sim_at([[[0.6, 25.0]]])
    ok = safe_moves(edge, MOVES)[0, 0]
    assert not ok[18] and ok[0] and ok[9]  # south off the map: no; north and east: yes


def test_two_robots_may_not_both_close_past_half_their_gap():
    sim = sim_at([[[10.0, 10.0], [12.5, 10.0]]])  # 2.5 m apart: 0.75 m each before the bisector's buffer
    ok = safe_moves(sim, np.array([[0.7, 0.0], [0.8, 0.0], [-0.8, 0.0], [0.0, 1.0]]))
    assert ok[0, 0].tolist() == [True, False, True, True]
    assert ok[0, 1].tolist() == [True, True, False, True]  # for the north robot "towards" is south


def test_shielded_random_robots_in_a_crowd_never_collide():
    """Every robot takes a random allowed move, 30 robots among 20 obstacles, 200 steps: the
    simulator's own collision checks never fire."""
    world = GasWorld(WorldConfig(n_robots=30, n_obstacles=20, shield=True, max_steps=200, remove_on_success=False,
                                 success_radius_m=0.01), 8, np.random.default_rng(4))
    world.reset()
    rng = np.random.default_rng(5)
    moved = 0
    for _ in range(200):
        mask = world.action_mask()
        score = np.where(mask, rng.random(mask.shape), -1.0)
        actions = np.where(mask.any(-1), score.argmax(-1), world.cfg.n_actions)
        before = world.sim.pos.copy()
        world.step(actions, mask)
        moved += int((np.linalg.norm(world.sim.pos - before, axis=-1) > 0).sum())
    assert world.collisions.sum() == 0 and world.robot_collisions.sum() == 0
    assert moved > 0.8 * 200 * 8 * 30  # and they did move


def test_the_world_replaces_a_forbidden_action_by_staying():
    world = GasWorld(WorldConfig(shield=True), 1, np.random.default_rng(0))
    world.reset()
    world.sim.pos[:] = [[[0.6, 25.0]]]
    south = 18
    _, reward, _, _ = world.step(np.array([[south]]))
    np.testing.assert_allclose(world.sim.pos, [[[0.6, 25.0]]])
    assert world.collisions.sum() == 0 and reward[0, 0] == 0.0


@pytest.mark.parametrize("shield", [False, True])
def test_without_the_shield_the_same_move_is_a_collision(shield):
    world = GasWorld(WorldConfig(shield=shield), 1, np.random.default_rng(0))
    world.reset()
    world.sim.pos[:] = [[[0.6, 25.0]]]
    world.step(np.array([[18]]))
    assert world.collisions.sum() == (0 if shield else 1)

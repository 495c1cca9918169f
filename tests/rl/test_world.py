import numpy as np
import pytest

from gasswarm.rl.world import GasWorld, WorldConfig
from gasswarm.batchsim.simulator import BatchSimulator


def world_at(robot, source, obstacles=None, **kw):
    """A one-map world with the robot and source placed by hand."""
    cfg = WorldConfig(**kw)
    w = GasWorld(cfg, 1, np.random.default_rng(0))
    w.reset()
    w.sources = np.array([source], float)
    obstacles = np.zeros((1, 0, 3)) if obstacles is None else np.array([obstacles], float)
    w.sim = BatchSimulator(w.plume, np.array([[robot]], float), w.sim.sensors, obstacles,
                           robot_radius_m=cfg.frame_radius_m, map_bounds_m=(0, 50, 0, 50),
                           ranging_max_m=cfg.ranging_max_m, rng=w.rng, source_offsets_ne_m=w.sources,
                           ranging_walls=True)
    w.start_distance = w.sim.distance_to_source()
    w.success[:] = False
    w.path_length[:] = 0
    return w


def action_towards(cfg, bearing_deg):
    return int(round(bearing_deg / (360 / cfg.n_actions))) % cfg.n_actions


def test_reward_is_the_cosine_to_the_source():
    w = world_at([25.0, 25.0], [25.0, 40.0])  # source due east
    cfg = w.cfg
    for bearing, expected in ((90, 1.0), (270, -1.0), (0, 0.0), (60, np.cos(np.radians(30)))):
        w = world_at([25.0, 25.0], [25.0, 40.0])
        _, r, _, _ = w.step(np.array([[action_towards(cfg, bearing)]]))
        assert r[0, 0] == pytest.approx(expected, abs=1e-9)


def test_collision_cancels_the_move_and_costs_r_collision():
    w = world_at([25.0, 25.0], [25.0, 40.0], obstacles=[[25.0, 27.5, 2.0]])
    _, r, _, _ = w.step(np.array([[action_towards(w.cfg, 90)]]))
    assert r[0, 0] == -2.0 and w.collisions[0, 0] == 1
    np.testing.assert_allclose(w.sim.pos[0, 0], [25.0, 25.0])


def test_success_pays_r_success_ends_the_robot_and_removes_it():
    w = world_at([25.0, 38.5], [25.0, 40.0])
    _, r, done, over = w.step(np.array([[action_towards(w.cfg, 90)]]))
    assert r[0, 0] == 2.0 and done[0, 0] and over[0] and w.success[0, 0] and w.steps_to_source[0, 0] == 1
    assert not w.sim.present[0, 0]
    _, r, _, _ = w.step(np.array([[0]]))
    assert r[0, 0] == 0.0  # a finished robot earns nothing more


def test_state_is_eq5_distance_differences_and_ranging():
    w = world_at([20.0, 20.0], [20.0, 40.0], obstacles=[[17.0, 20.0, 1.0]], n_sensors=4, frame_radius_m=0.5)
    obs = w.observe()[0, 0]
    sensors = np.array([20.0, 20.0]) + w.sim.sensors  # at 0, 90, 180, 270 deg: N, E, S, W of the centre
    d = np.linalg.norm(sensors - [20.0, 40.0], axis=1)
    np.testing.assert_allclose(obs[:3], d[1:] - d[0], atol=1e-9)
    assert obs[0] < 0  # the east sensor is nearer the source than the north one
    assert obs[3] == pytest.approx(3.0 - 1.0 - 0.5)  # surface gap to the obstacle due south
    assert obs[4] == pytest.approx(np.pi)


def test_noise_perturbs_distances_with_mu_noise():
    w = world_at([20.0, 20.0], [20.0, 40.0], mu_noise=0.4)
    clean = world_at([20.0, 20.0], [20.0, 40.0]).observe()[0, 0, :5]
    diffs = np.array([w.observe()[0, 0, :5] - clean for _ in range(3000)])
    assert np.std(diffs) == pytest.approx(0.4 * np.sqrt(2), rel=0.05)  # difference of two noisy distances


def test_maps_keep_every_start_connected_and_clear():
    w = GasWorld(WorldConfig(n_obstacles=20, n_robots=5), 64, np.random.default_rng(3))
    w.reset()
    obs = w.sim.obstacles
    assert w._connected(obs, w.sources, w.sim.pos).all()
    gap = np.linalg.norm(obs[:, None, :, :2] - w.sim.pos[:, :, None], axis=-1) - obs[:, None, :, 2]
    assert (gap[..., :][obs[:, None, :, 2].repeat(5, 1) > 0] > w.cfg.frame_radius_m).all()
    assert (np.linalg.norm(w.sim.pos - w.sources[:, None], axis=-1) >= w.cfg.min_start_distance_m).all()
    assert (obs[..., 2] > 0).sum(axis=1).mean() > 15


def test_connectivity_check_sees_a_wall():
    w = GasWorld(WorldConfig(), 1, np.random.default_rng(0))
    wall = np.array([[[n, 25.0, 2.0] for n in np.arange(0, 52, 3.0)]])
    sources, starts = np.array([[25.0, 10.0]]), np.array([[[25.0, 40.0]]])
    assert not w._connected(wall, sources, starts)[0]
    gap = wall.copy()
    gap[0, 8, 2] = 0.0  # one obstacle missing: a way through
    assert w._connected(gap, sources, starts)[0]


def test_random_formation_changes_every_episode():
    w = GasWorld(WorldConfig(formation="random"), 2, np.random.default_rng(0))
    w.reset()
    first = w.sim.sensors.copy()
    w.reset()
    assert first.shape == (2, 1, 6, 2) and not np.allclose(first, w.sim.sensors)


def test_gymnasium_and_pettingzoo_checkers():
    import gymnasium
    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import parallel_api_test

    from gasswarm.rl.envs import GasSwarmEnv

    env = gymnasium.make("gasswarm/GasSeek-v0", n_obstacles=20, mu_noise=0.4)
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (7,) and env.action_space.n == 36
    parallel_api_test(GasSwarmEnv(n_robots=5, n_obstacles=10), num_cycles=150)
    rich = gymnasium.make("gasswarm/GasSeek-v0", n_obstacles=20, shield=True, ranging_beams=8, neighbours=2)
    check_env(rich.unwrapped)
    obs, info = rich.reset(seed=3)
    assert obs.shape == (7 + 8 + 4,) and info["action_mask"].shape == (36,)
    parallel_api_test(GasSwarmEnv(n_robots=5, n_obstacles=10, shield=True, ranging_beams=8, neighbours=2),
                      num_cycles=150)


def test_a_fixed_formation_is_the_same_on_every_robot_and_episode():
    from pydantic import ValidationError

    angles = (0.0, 10.0, 100.0, 170.0, 250.0, 300.0)
    cfg = WorldConfig(n_robots=3, formation="fixed", sensor_angles_deg=angles)
    world = GasWorld(cfg, 4, np.random.default_rng(0))
    world.reset()
    expected = 0.5 * np.stack([np.cos(np.radians(angles)), np.sin(np.radians(angles))], -1)
    np.testing.assert_allclose(world.sim.basis_ned()[2, 1], expected)
    with pytest.raises(ValidationError, match="needs sensor_angles_deg with n_sensors = 6 angles"):
        WorldConfig(formation="fixed", sensor_angles_deg=(0.0, 90.0))
    with pytest.raises(ValidationError, match="only for formation 'fixed'"):
        WorldConfig(sensor_angles_deg=angles)

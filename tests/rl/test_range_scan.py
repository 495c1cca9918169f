import numpy as np

from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.core.rotation import ring_directions
from gasswarm.batchsim.simulator import BatchSimulator
from gasswarm.rl.world import GasWorld, WorldConfig
from gasswarm.fields.plumes import SqrtDistancePlume
from gasswarm.rl.range_scan import free_distances, nearest_neighbours



def sim_at(starts, obstacles=None, ranging_max_m=5.0):
    return BatchSimulator(SqrtDistancePlume(), np.asarray(starts, float), SensorGeometry.ring(6, 0.5).positions_body_m,
                          None if obstacles is None else np.asarray(obstacles, float), robot_radius_m=0.5,
                          map_bounds_m=(0.0, 50.0, 0.0, 50.0), ranging_max_m=ranging_max_m)


def marched(sim, e, i, u, step=1e-3):
    """Brute force: walk the frame along u until it overlaps something."""
    p0, r = sim.pos[e, i], sim.robot_radius_m
    for t in np.arange(0.0, sim.ranging_max_m, step):
        q = p0 + t * u
        hit = any(orad > 0 and np.hypot(*(q - (on, oe))) < orad + r for on, oe, orad in sim.obstacles[e])
        hit |= any(j != i and np.hypot(*(q - sim.pos[e, j])) < 2 * r for j in range(sim.n_robots))
        n0, n1, e0, e1 = sim.map_bounds_m
        hit |= not (n0 + r <= q[0] <= n1 - r and e0 + r <= q[1] <= e1 - r)
        if hit:
            return t
    return sim.ranging_max_m


def test_free_distances_straight_ahead_and_against_brute_force():
    sim = sim_at([[[10.0, 10.0], [10.0, 13.0]], [[1.5, 48.0], [30.0, 30.0]]],
                 obstacles=[[[14.0, 10.0, 2.0], [0.0, 0.0, 0.0]], [[33.0, 31.0, 1.0], [26.0, 28.0, 2.0]]])
    u = ring_directions(16)
    d = free_distances(sim, u)
    assert abs(d[0, 0, 0] - 1.5) < 1e-9  # north: obstacle centre 4 m away, reach 2.5 m
    assert abs(d[0, 0, 4] - 2.0) < 1e-9  # east: the other robot 3 m away, reach 1 m
    assert abs(d[1, 0, 8] - 1.0) < 1e-9  # south: the map's edge at 0 (frame radius 0.5)
    for e in range(2):
        for i in range(2):
            for b in range(len(u)):
                assert abs(d[e, i, b] - marched(sim, e, i, u[b])) < 2e-3, (e, i, b)


def test_nearest_neighbours_are_sorted_in_range_and_zero_padded():
    sim = sim_at([[[10.0, 10.0], [10.0, 14.0], [12.0, 10.0], [40.0, 40.0]]])
    n = nearest_neighbours(sim, 3)
    np.testing.assert_allclose(n[0, 0], [[2.0, 0.0], [0.0, 4.0], [0.0, 0.0]])  # the far one is out of range
    sim.present[0, 2] = False  # landed: not seen
    np.testing.assert_allclose(nearest_neighbours(sim, 3)[0, 0], [[0.0, 4.0], [0.0, 0.0], [0.0, 0.0]])


def test_a_world_with_a_scan_and_neighbours_observes_them_after_eq5():
    cfg = WorldConfig(n_robots=4, n_obstacles=5, ranging_beams=8, neighbours=2)
    world = GasWorld(cfg, 3, np.random.default_rng(0))
    obs = world.reset()
    assert obs.shape == (3, 4, cfg.obs_dim) and cfg.obs_dim == 5 + 2 + 8 + 4
    np.testing.assert_allclose(obs[..., 7:15], free_distances(world.sim, ring_directions(8)))
    np.testing.assert_allclose(obs[..., 15:], nearest_neighbours(world.sim, 2).reshape(3, 4, 4))

"""Richer ranging for the RL world than the paper's (d_min, theta_min): a scan of free distances
along fixed directions, and the nearest neighbours' positions, as a 2-D lidar and the swarm's
shared positions would give them. Arrays are (E, R, ...) as in the batch simulator."""

from __future__ import annotations

import numpy as np

from gasswarm.batchsim.simulator import BatchSimulator


def free_distances(sim: BatchSimulator, directions: np.ndarray) -> np.ndarray:
    """(E, R, B): how far each robot's frame can travel along each unit direction (B, 2) before
    it touches an obstacle, another present robot or the map's edge, clipped to ranging_max_m.
    A disc of radius r sweeping along u meets a circle of radius c at centre distance w when
    |w - t u| = c + r, i.e. at t = w.u - sqrt((c + r)^2 - |w x u|^2)."""
    u = np.asarray(directions, dtype=float)
    r, cap = sim.robot_radius_m, sim.ranging_max_m
    best = np.full((*sim.pos.shape[:2], len(u)), cap)
    circles = []  # (E, R, K, 2) centre offsets and (E, R, K) reach, per kind of surface
    if sim.obstacles.shape[1]:
        rel = sim.obstacles[:, None, :, :2] - sim.pos[:, :, None, :]
        reach = np.where(sim.obstacles[:, None, :, 2] > 0, sim.obstacles[:, None, :, 2] + r, -1.0)
        circles.append((rel, np.broadcast_to(reach, rel.shape[:-1])))
    if sim.n_robots > 1:
        rel = sim.pos[:, None, :, :] - sim.pos[:, :, None, :]
        others = sim.present[:, None, :] & ~np.eye(sim.n_robots, dtype=bool)
        circles.append((rel, np.where(others, 2 * r, -1.0)))
    for rel, reach in circles:
        along = np.einsum("erkc,bc->erkb", rel, u)
        cross = rel[..., None, 0] * u[:, 1] - rel[..., None, 1] * u[:, 0]
        inside = reach[..., None] ** 2 - cross ** 2
        t = along - np.sqrt(np.maximum(inside, 0.0))
        hit = (inside > 0) & (along > 0) & (reach[..., None] > 0)
        best = np.minimum(best, np.where(hit, np.maximum(t, 0.0), np.inf).min(axis=2))
    if sim.map_bounds_m is not None:
        n0, n1, e0, e1 = sim.map_bounds_m
        pn, pe = sim.pos[..., 0:1], sim.pos[..., 1:2]
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = np.where(u[:, 0] > 1e-12, (n1 - r - pn) / u[:, 0], np.where(u[:, 0] < -1e-12, (n0 + r - pn) / u[:, 0], np.inf))
            te = np.where(u[:, 1] > 1e-12, (e1 - r - pe) / u[:, 1], np.where(u[:, 1] < -1e-12, (e0 + r - pe) / u[:, 1], np.inf))
        best = np.minimum(best, np.maximum(np.minimum(tn, te), 0.0))
    return np.minimum(best, cap)


def nearest_neighbours(sim: BatchSimulator, count: int) -> np.ndarray:
    """(E, R, count, 2): the offsets (north, east) of the `count` nearest other present robots
    within ranging_max_m, nearest first; zeros where there are fewer."""
    shape = (*sim.pos.shape[:2], count, 2)
    if sim.n_robots < 2 or count == 0:
        return np.zeros(shape)
    rel = sim.pos[:, None, :, :] - sim.pos[:, :, None, :]  # (E, R, R, 2): i -> j
    d = np.sqrt((rel * rel).sum(axis=-1))
    seen = sim.present[:, None, :] & ~np.eye(sim.n_robots, dtype=bool) & (d <= sim.ranging_max_m)
    d = np.where(seen, d, np.inf)
    k = min(count, sim.n_robots - 1)
    order = np.argsort(d, axis=-1)[..., :k]
    out = np.zeros(shape)
    near = np.take_along_axis(rel, order[..., None], axis=2)
    out[..., :k, :] = np.where(np.isfinite(np.take_along_axis(d, order, axis=2))[..., None], near, 0.0)
    return out

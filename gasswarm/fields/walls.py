"""Walls as line segments [n0, e0, n1, e1] (m): how things go round them (reflected, slid along),
which points see which, the shortest way round. Batched: moves (E, P, 2), walls (E, K, 4). Which
moves cross them and how far a point is from them: core/walls.py, imported here."""

from __future__ import annotations

import numpy as np

from gasswarm.core.walls import crossings, distance_to_walls  # noqa: F401 - the simulator's names for them


def reflect_across_walls(start: np.ndarray, end: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """end (E, P, 2) mirrored across the first wall (E, K, 4) that the move start -> end crosses."""
    if walls.shape[-2] == 0:
        return end
    hits = crossings(start, end, walls)
    if not hits.any():
        return end
    k = np.argmax(hits, axis=-1)[..., None, None]  # the first wall crossed (one reflection a step)
    a = np.take_along_axis(np.broadcast_to(walls[:, None, :, :2], (*hits.shape, 2)), k, axis=2)[:, :, 0]
    s = np.take_along_axis(np.broadcast_to(walls[:, None, :, 2:] - walls[:, None, :, :2], (*hits.shape, 2)), k,
                           axis=2)[:, :, 0]
    n = np.stack([-s[..., 1], s[..., 0]], axis=-1)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    depth = ((end - a) * n).sum(axis=-1, keepdims=True)
    return np.where(hits.any(axis=-1)[..., None], end - 2.0 * depth * n, end)


def slide_along_walls(pos: np.ndarray, vel: np.ndarray, walls: np.ndarray, reach_m: float,
                      bounds_m: tuple[float, float, float, float] | None = None,
                      closed_ends: np.ndarray | None = None, held: np.ndarray | None = None) -> np.ndarray:
    """vel (E, P, 2) of things at pos (E, P, 2) with the part into the nearest wall turned along
    it, where that wall is within reach_m: the same speed, along the wall, towards its nearer end
    when the motion is square on to it. Air flows round a wall this way (a slip condition, no
    wake), and a robot with a range sensor follows one. An end within reach_m of the room's
    edge (bounds_m: north_min, north_max, east_min, east_max), or marked in closed_ends (E, K, 2)
    bool (each wall's first and second end), is closed: it goes the other way, square on or not
    (along a wall towards a closed end it would stand in the corner). `held` (E, P, 2), [wall
    index, direction] or NaN, read and updated in place: the way chosen along a wall is kept
    until the thing is out of its reach (without it, a command towards a goal behind a wall with
    both ends open swung between the goal's side and the nearer end, and stood at the wall)."""
    if walls.shape[-2] == 0:
        return vel
    d = distance_to_walls(pos, walls)  # (E, P, K)
    k = np.argmin(d, axis=-1)
    near = np.take_along_axis(d, k[..., None], -1)[..., 0] < reach_m
    if held is not None:
        held[~near] = np.nan  # out of reach of every wall: a new choice next time
    if not near.any():
        return vel
    w = np.take_along_axis(walls[:, None], k[..., None, None], axis=2)[:, :, 0]  # (E, P, 4)
    a, b = w[..., :2], w[..., 2:]
    t = (b - a) / np.maximum(np.linalg.norm(b - a, axis=-1, keepdims=True), 1e-12)
    normal = np.stack([-t[..., 1], t[..., 0]], -1)
    side = np.sign(((pos - a) * normal).sum(-1, keepdims=True))  # which side it is on
    into = ((vel * normal).sum(-1, keepdims=True) * side) < 0
    along = (vel * t).sum(-1, keepdims=True)
    speed = np.linalg.norm(vel, axis=-1, keepdims=True)
    da, db = np.linalg.norm(pos - a, axis=-1, keepdims=True), np.linalg.norm(pos - b, axis=-1, keepdims=True)
    shut_a = shut_b = np.zeros(da.shape, dtype=bool)
    if bounds_m is not None:
        n0, n1, e0, e1 = bounds_m
        closed = lambda p: ((p[..., :1] - n0 < reach_m) | (n1 - p[..., :1] < reach_m)  # noqa: E731
                            | (p[..., 1:] - e0 < reach_m) | (e1 - p[..., 1:] < reach_m))
        shut_a, shut_b = closed(a), closed(b)
    if closed_ends is not None:
        ends = np.take_along_axis(np.asarray(closed_ends, dtype=bool)[:, None], k[..., None, None], axis=2)[:, :, 0]
        shut_a, shut_b = shut_a | ends[..., :1], shut_b | ends[..., 1:]
    da, db = np.where(shut_a, np.inf, da), np.where(shut_b, np.inf, db)
    to_end = np.where(da < db, -1.0, 1.0)
    direction = np.where(np.abs(along) > 0.2 * speed, np.sign(along), to_end)
    if held is not None:  # the way chosen along this wall before, while still in its reach
        same = (held[..., :1] == k[..., None]) & np.isfinite(held[..., 1:])
        direction = np.where(same, held[..., 1:], direction)
    # along it towards a closed end: the other way, unless that is closed too
    direction = np.where((direction < 0) & shut_a & ~shut_b, 1.0, np.where((direction > 0) & shut_b & ~shut_a,
                                                                           -1.0, direction))
    turned = near[..., None] & into
    if held is not None:
        held[...] = np.where(turned, np.concatenate([k[..., None].astype(float), direction], axis=-1), held)
    return np.where(turned, direction * t * speed, vel)


def visible(points: np.ndarray, targets: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """(E, P, Q) bool: the straight line from points (E, P, 2) to targets (E, Q, 2) crosses no wall."""
    E, P, Q = points.shape[0], points.shape[1], targets.shape[1]
    if walls.shape[-2] == 0:
        return np.ones((E, P, Q), dtype=bool)
    start = np.broadcast_to(points[:, :, None], (E, P, Q, 2)).reshape(E, P * Q, 2)
    end = np.broadcast_to(targets[:, None], (E, P, Q, 2)).reshape(E, P * Q, 2)
    return ~crossings(start, end, walls).any(-1).reshape(E, P, Q)


def shortest_path_m(start: np.ndarray, goal: np.ndarray, walls: np.ndarray, clearance_m: float,
                    bounds_m: tuple[float, float, float, float]) -> np.ndarray:
    """(E, P) the length (m) of the shortest way from start (E, P, 2) to goal (E, 2) round the walls
    (E, K, 4), kept `clearance_m` off their ends: the straight line where nothing is in the way,
    else through the walls' free ends (a visibility graph). An end within clearance_m of the room's
    edge (bounds_m; within 2 clearance_m along the wall) is closed. Unreachable: inf. Not judged
    here: the clearance along a leg (a leg may pass an end closer than clearance_m), a gap
    between two walls narrower than 2 clearance_m (taken as open), and a line along a wall
    (crossings() takes a parallel move as no crossing): none arises on the experiment's maps."""
    direct = np.linalg.norm(start - goal[:, None], axis=-1)
    if walls.shape[-2] == 0:
        return direct
    a, b = walls[..., :2], walls[..., 2:]
    along = (b - a) / np.maximum(np.linalg.norm(b - a, axis=-1, keepdims=True), 1e-12)
    nodes = np.concatenate([a - clearance_m * along, b + clearance_m * along], axis=1)  # (E, 2K, 2)
    n0, n1, e0, e1 = bounds_m
    c = clearance_m
    open_end = ((nodes[..., 0] > n0 + c) & (nodes[..., 0] < n1 - c) & (nodes[..., 1] > e0 + c)
                & (nodes[..., 1] < e1 - c))
    gap = lambda p, q, seen: np.where(seen, np.linalg.norm(p[:, :, None] - q[:, None], axis=-1), np.inf)  # noqa: E731
    between = gap(nodes, nodes, visible(nodes, nodes, walls) & open_end[:, :, None] & open_end[:, None])
    to_goal = gap(nodes, goal[:, None], visible(nodes, goal[:, None], walls) & open_end[..., None])[..., 0]  # (E, 2K)
    for _ in range(nodes.shape[1]):  # Bellman-Ford: every node's way to the goal over the others
        to_goal = np.minimum(to_goal, (between + to_goal[:, None, :]).min(axis=-1))
    from_start = gap(start, nodes, visible(start, nodes, walls) & open_end[:, None])  # (E, P, 2K)
    via = (from_start + to_goal[:, None]).min(axis=-1)
    seen = visible(start, goal[:, None], walls)[..., 0]
    return np.where(seen, direct, via)

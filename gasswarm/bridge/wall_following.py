"""Wall-following: how a vehicle goes round the site map's walls, as the simulator's robots do."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from gasswarm.core.envelope_limits import EnvelopeLimits, stopping_distance_m
from gasswarm.fields.walls import slide_along_walls

# a command into a wall turns along it from this far beyond where the envelope aims to stop it,
# plus the distance the vehicle needs to stop (the envelope's law would otherwise stop it square on)
WALL_FOLLOW_MARGIN_M = 0.5


def follow_walls(limits: EnvelopeLimits, pos_ne_m: np.ndarray, vel_ne_mps: np.ndarray) -> np.ndarray:
    """The wall-following rule of the simulator's robots (fields/walls.py): near a wall of the
    site map, the part of a command into it turns along it at the same speed, towards its nearer
    open end when the command is square on, and away from an end that is closed (closed_ends).
    The envelope alone would keep the vehicle off the wall but stop it there, square on; this
    goes round, as the simulator's robots do."""
    walls = limits.walls
    if walls is None or not len(walls):
        return vel_ne_mps
    speed = float(np.hypot(*vel_ne_mps))
    reach = limits.wall_clearance_m + limits.fence_standoff_m + WALL_FOLLOW_MARGIN_M + stopping_distance_m(limits, speed)
    if speed == 0.0 or walls.clearance_m(pos_ne_m) > reach:
        return vel_ne_mps
    pos = np.asarray(pos_ne_m, dtype=float)[None, None, :2]
    return slide_along_walls(pos, np.asarray(vel_ne_mps, dtype=float)[None, None], walls.as_array()[None], reach,
                             closed_ends=closed_ends(limits)[None])[0, 0]


@lru_cache(maxsize=16)
def closed_ends(limits: EnvelopeLimits) -> np.ndarray:
    """(K, 2) bool: each wall's first and second end is closed, no way round it: outside the
    fence, or the gap from it to the fence or to another wall narrower than a vehicle needs to
    pass (its clearance and the envelope's stand-off on both sides)."""
    walls = limits.walls
    rows = walls.as_array()
    need = 2.0 * (limits.wall_clearance_m + limits.fence_standoff_m)
    shut = np.zeros((len(rows), 2), dtype=bool)
    for k, row in enumerate(rows):
        for j, end in enumerate((row[:2], row[2:])):
            fence = limits.fence
            if fence is not None and (not fence.inside(end) or float(np.min(fence.edges(end).distance_m)) < need):
                shut[k, j] = True
                continue
            others = np.delete(walls.edges(end).distance_m, k)
            shut[k, j] = bool(len(others) and np.min(others) < need)
    return shut

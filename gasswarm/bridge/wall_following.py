"""Wall-following: how a vehicle goes round the site map's walls, as the simulator's robots do."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from gasswarm.core.envelope_limits import EnvelopeLimits, stopping_distance_m
from gasswarm.fields.walls import slide_along_walls

# a command into a wall turns along it from this far beyond where the envelope aims to stop it,
# plus the distance the vehicle needs to stop (the envelope's law would otherwise stop it square on)
WALL_FOLLOW_MARGIN_M = 0.5
# the way chosen along a wall is forgotten this many probe reaches from it (past the end of a wall
# 20 m long, with the goal behind its middle, the way round went 5.3 m from the end: 1 reach
# forgot it there, and it turned back)
HELD_REACH_FACTOR = 2.0


def follow_walls(limits: EnvelopeLimits, pos_ne_m: np.ndarray, vel_ne_mps: np.ndarray,
                 held: np.ndarray | None = None) -> np.ndarray:
    """The wall-following rule of the simulator's robots (fields/walls.py): where a command would
    take the vehicle near a wall of the site map (its straight line over the reach below comes
    within the clearance and the envelope's stand-off of one), the part of it into the nearest
    wall turns along it at the same speed, towards its nearer open end when the command is
    square on, and away from an end that is closed (closed_ends). The envelope alone would keep
    the vehicle off the wall but stop it there, square on; this goes round, as the simulator's
    robots do. `held` ((1, 1, 2), the vehicle's own, NaN at first; the guidance clears it at
    each leg): the way it chose along a wall, kept, over the command's own lean along it, while
    the command still leads into that wall's side and the vehicle is within its reach (a goal
    behind the wall's middle: a fresh choice each tick swung it between the goal's side and the
    nearer end, and it stood at the wall; past the end, a fresh choice turned it back along
    the wall). The cost: a goal that moves to the other side is reached round the end chosen."""
    walls = limits.walls
    if walls is None or not len(walls):
        return vel_ne_mps
    pos, vel = np.asarray(pos_ne_m, dtype=float)[:2], np.asarray(vel_ne_mps, dtype=float)
    speed = float(np.hypot(*vel))
    if not (math.isfinite(speed) and speed > 0.0 and np.all(np.isfinite(pos))):
        return vel_ne_mps  # a stop, or the envelope's to stop (non-finite)
    aim = limits.wall_clearance_m + limits.fence_standoff_m
    reach = aim + WALL_FOLLOW_MARGIN_M + stopping_distance_m(limits, min(speed, limits.max_speed_mps))
    clear = walls.distance_to_move_m(pos, pos + vel * (reach / speed)) >= aim
    if held is not None and np.isfinite(held).all():
        k = int(held[0, 0, 0])
        normal, first_end = walls.normal(k), np.asarray(walls.segments_ne_m[k][:2])
        into = float(vel @ normal) * np.sign(float((pos - first_end) @ normal)) < 0
        if not into or float(walls.edges(pos).distance_m[k]) > HELD_REACH_FACTOR * (reach + aim):
            # it no longer leads into that wall's side (it is round), or it is well out of the
            # probe's reach (past an end, the way round takes it some metres beyond it)
            held[...] = np.nan
    if clear:  # the way on is clear (past a wall's end, say): as commanded, the way chosen kept
        return vel_ne_mps
    # every wall in reach (the probe above judged that): the nearest one's rule
    return slide_along_walls(pos[None, None], vel[None, None], walls.as_array()[None], np.inf,
                             closed_ends=closed_ends(limits)[None], held=held)[0, 0]


@lru_cache(maxsize=16)
def closed_ends(limits: EnvelopeLimits) -> np.ndarray:
    """(K, 2) bool: each wall's first and second end is closed, no way round it: outside the
    fence, or the gap from it to the fence or to another wall narrower than a vehicle needs to
    pass. (Two walls that cross leave their ends open, and a vehicle sliding along one stops at
    the other: not handled.)"""
    walls = limits.walls
    rows = walls.as_array()
    # to pass, a vehicle keeps the clearance and the envelope's stand-off off the wall's end, and
    # the stand-off off the fence (or the same off the other wall)
    past_fence = limits.wall_clearance_m + 2.0 * limits.fence_standoff_m
    between_walls = 2.0 * (limits.wall_clearance_m + limits.fence_standoff_m)
    shut = np.zeros((len(rows), 2), dtype=bool)
    for k, row in enumerate(rows):
        for j, end in enumerate((row[:2], row[2:])):
            fence = limits.fence
            if fence is not None and (not fence.inside(end) or float(np.min(fence.edges(end).distance_m)) < past_fence):
                shut[k, j] = True
                continue
            others = np.delete(walls.edges(end).distance_m, k)
            shut[k, j] = bool(len(others) and np.min(others) < between_walls)
    shut.setflags(write=False)  # cached: one array for every caller
    return shut

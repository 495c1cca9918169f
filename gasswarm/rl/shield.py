"""A safety shield for discrete moves in the batch simulator: which of a robot's candidate moves
can be carried out without a collision, whatever the other robots do in the same step.

Static surfaces (obstacles, the map's edges) are checked at the move's end, as the simulator
does. Against the other robots each one keeps to its buffered Voronoi cell (Zhou et al. 2017,
"Fast, on-line collision avoidance for dynamic vehicles using buffered Voronoi cells"): robot i
may move no further towards robot j than to r short of the bisector of their positions, so
with both shielded their frames cannot meet. It is the discrete form of the bridge's separation
layer, where each vehicle takes half of the closing allowed (bridge/safety_envelope.py). Each
robot needs only the positions of the neighbours within two moves of it, which its ranging
sensor covers; staying where it is always satisfies the cell.
"""

from __future__ import annotations

import numpy as np

from gasswarm.batchsim.simulator import BatchSimulator

MARGIN_M = 1e-6  # kept from every boundary, so a move that is safe is safe in floating point


def safe_moves(sim: BatchSimulator, moves_ne_m: np.ndarray) -> np.ndarray:
    """(E, R, A) True where robot (e, i) can carry out move a of moves_ne_m (A, 2) this step."""
    moves = np.asarray(moves_ne_m, dtype=float)
    r = sim.robot_radius_m
    pos = sim.pos
    dest = pos[:, :, None, :] + moves  # (E, R, A, 2)
    qn, qe = dest[..., 0], dest[..., 1]
    ok = np.ones(qn.shape, dtype=bool)
    if sim.map_bounds_m is not None:
        n0, n1, e0, e1 = sim.map_bounds_m
        lo, hi = r + MARGIN_M, -r - MARGIN_M
        ok &= (qn >= n0 + lo) & (qn <= n1 + hi) & (qe >= e0 + lo) & (qe <= e1 + hi)
    if sim.obstacles.shape[1]:
        on, oe, orad = (sim.obstacles[:, None, None, :, k] for k in range(3))  # (E, 1, 1, K)
        dn, de = qn[..., None] - on, qe[..., None] - oe
        clear = (dn * dn + de * de >= (orad + r + MARGIN_M) ** 2) | (orad <= 0)
        ok &= clear.all(axis=-1)
    if sim.n_robots > 1:
        ok &= _within_voronoi_cells(sim, moves)
    return ok


def _within_voronoi_cells(sim: BatchSimulator, moves: np.ndarray) -> np.ndarray:
    """(E, R, A): move a keeps robot i at least r inside the bisector with every present
    neighbour j: move . n_ij <= d_ij / 2 - r, n_ij the unit vector from i to j."""
    r = sim.robot_radius_m
    rel = sim.pos[:, None, :, :] - sim.pos[:, :, None, :]  # (E, R, R, 2): i -> j
    d = np.sqrt((rel * rel).sum(axis=-1))
    reach = 2 * r + 2 * float(np.linalg.norm(moves, axis=-1).max()) + 1.0  # farther ones cannot bind
    n_robots = sim.n_robots
    relevant = sim.present[:, None, :] & ~np.eye(n_robots, dtype=bool) & (d < reach)
    normals = rel / np.maximum(d, 1e-12)[..., None]
    slack = d / 2 - r - MARGIN_M  # (E, R, R)
    along = np.einsum("eijk,ak->eija", normals, moves)  # (E, R, R, A)
    return ~(relevant[..., None] & (along > slack[..., None])).any(axis=2)

"""Roll a batched controller through the batch simulator for a fixed number of steps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gasswarm.core.batch import BatchObservation
from gasswarm.core.path_metrics import path_efficiency
from gasswarm.batchsim.simulator import BatchSimulator


@dataclass
class RolloutResult:
    final_distance_m: np.ndarray  # (E, R) distance to the source after the last step
    path_length_m: np.ndarray  # (E, R) distance flown
    start_distance_m: np.ndarray  # (E, R)
    collisions: np.ndarray  # (E, R) cancelled moves
    trajectory: np.ndarray | None  # (T + 1, E, R, 2) when recorded

    @property
    def path_efficiency(self) -> np.ndarray:
        """Straight-line distance covered / path flown (1 = a straight line to where it ended)."""
        return path_efficiency(self.start_distance_m, self.final_distance_m, self.path_length_m)


def rollout(sim: BatchSimulator, controller, steps: int, record: bool = False) -> RolloutResult:
    start = sim.distance_to_source()
    path = np.zeros(start.shape)
    collisions = np.zeros(start.shape, dtype=int)
    traj = [sim.pos.copy()] if record else None
    valid = None
    for _ in range(steps):
        values = sim.sense()
        if valid is None:
            valid = np.ones(values.shape, dtype=bool)
        cmd = controller.decide_batch(BatchObservation(values, valid, sim.basis_ned(), sim.pos, sim.dt_s,
                                                       vel_ne_mps=sim.vel))
        before = sim.pos
        result = sim.step(cmd.vel_ne_mps)
        path += np.linalg.norm(sim.pos - before, axis=-1)
        collisions += result.collided
        sim.plume.advance(sim.dt_s)
        if record:
            traj.append(sim.pos.copy())
    return RolloutResult(sim.distance_to_source(), path, start, collisions,
                         np.stack(traj) if record else None)

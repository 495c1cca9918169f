"""ExecutorChoice: which backend an experiment's command line asks for, checked, and the
executor it builds."""

from __future__ import annotations

from dataclasses import dataclass

from gasswarm.experiments.executors.base import Executor
from gasswarm.experiments.executors.local import InProcessExecutor, PoolExecutor

BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class ExecutorChoice:
    """cluster 'local': in this process (jobs None or 1) or a pool of `jobs` processes; 'ray':
    Ray at ray_address, or (no address) a Ray started here with `jobs` CPUs (None: all of them).
    A cluster's CPUs are its own: jobs with an address is a mistake."""

    jobs: int | None = None
    cluster: str = "local"
    ray_address: str | None = None

    def __post_init__(self) -> None:
        if self.cluster not in BACKENDS:
            raise ValueError(f"--cluster must be one of {', '.join(BACKENDS)}, got {self.cluster!r}")
        if self.jobs is not None and self.jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {self.jobs}")
        if self.ray_address is not None and self.cluster != "ray":
            raise ValueError(f"--ray-address {self.ray_address!r} needs --cluster ray")
        if self.ray_address is not None and self.jobs is not None:
            raise ValueError(f"--jobs {self.jobs} with --ray-address: the cluster's CPUs decide how many tasks run "
                             "at a time (--jobs sizes a Ray started here)")

    def build(self) -> Executor:
        if self.cluster == "ray":
            from gasswarm.experiments.executors.ray_cluster import RayExecutor

            return RayExecutor(self.ray_address, self.jobs)
        return InProcessExecutor() if (self.jobs or 1) == 1 else PoolExecutor(self.jobs)

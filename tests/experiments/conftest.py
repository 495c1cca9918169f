"""A Ray head on loopback with 2 CPUs for the tests that run experiments on Ray (one xdist
group: one head for all of them)."""

import pytest

from tests.experiments.listeners import listeners


@pytest.fixture(scope="session")
def ray_head():
    """The head's GCS address; the head as the executor starts one (loopback only)."""
    ray = pytest.importorskip("ray")
    from gasswarm.experiments.executors.ray_cluster import single_machine

    with single_machine(True):
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="warning")
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


def ray_listeners() -> set[tuple[str, int, bool]]:
    """The listening sockets of this machine's Ray processes, (address, port, on loopback) (and
    of none other: the other xdist worker's SITL may listen where it likes)."""
    return listeners(lambda cmdline: "ray" in cmdline)

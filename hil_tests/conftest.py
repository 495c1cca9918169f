"""Shared fixtures for the tests that open real loopback sockets."""

import random
import socket

import pytest

from gasswarm.autopilots.link_faults import LinkFaults
from gasswarm.autopilots.mock.autopilot import PORT_STRIDE, PX4_LOCAL_PORT_OFFSET, MockAutopilot
from gasswarm.autopilots.mock.options import MockOptions
from gasswarm.autopilots.mock.types import MockVehicleParams


def _bindable(port: int, kind: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def free_base_port(vehicles: int, transport: str) -> int:
    """A base port whose whole SITL-style block (and the PX4 local ports) is free on loopback."""
    stride = PORT_STRIDE[transport]
    kind = socket.SOCK_STREAM if transport == "tcp" else socket.SOCK_DGRAM
    for _ in range(200):
        base = random.randrange(20000, 40000)
        ports = [base + stride * i for i in range(vehicles)]
        if transport == "udp":
            ports += [p + PX4_LOCAL_PORT_OFFSET for p in ports]
        if all(_bindable(p, kind) for p in ports):
            return base
    raise RuntimeError("no free loopback port block")


@pytest.fixture
def mock_factory():
    """Start MockAutopilots in threads on free ports; all are stopped at the end of the test."""
    started = []

    def make(flavour: str, vehicles: int = 1, speedup: float = 10.0, ekf_ready_s: float = 1.0, **kw):
        transport = kw.pop("transport", None) or ("tcp" if flavour == "ardupilot" else "udp")
        params = kw.pop("params", None) or MockVehicleParams(ekf_ready_s=ekf_ready_s)
        options = MockOptions(flavour=flavour, speedup=speedup, transport=transport,
                              base_port=free_base_port(vehicles, transport), faults=kw.pop("faults", LinkFaults()))
        mock = MockAutopilot(vehicles, options, params=params, **kw)
        started.append(mock.start())
        return mock

    yield make
    for m in started:
        m.stop()

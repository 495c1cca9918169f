"""exchange_readings: only a controller that listens shares its level and hears the others'."""

from types import SimpleNamespace

import numpy as np

from gasswarm.bridge.reading_sharing import exchange_readings
from gasswarm.config.controller_registry import build_controller
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry

GEOMETRY = SensorGeometry.ring(6, 0.25)


class Link:
    def __init__(self, sysid: int) -> None:
        self.sysid, self.sent, self.heard, self.readings = sysid, [], [], {}

    def share_reading(self, value: float) -> bytes:
        self.sent.append(value)
        return b"GAS"

    def hear_shared(self, buf: bytes) -> None:
        self.heard.append(buf)

    def peer_readings(self) -> dict:
        return self.readings

    def peers(self) -> dict:
        return {}


def run_of(controller, sysid: int) -> SimpleNamespace:
    return SimpleNamespace(controller=controller, link=Link(sysid), shared_s=-np.inf, readings_shared=0,
                           heard_s={}, readings_heard={},
                           last_state=SimpleNamespace(pos_ne_m=np.array([float(sysid), 0.0, -5.0])))


def frame() -> SensorFrame:
    values = np.linspace(1.0, 6.0, 6)
    return SensorFrame(time_s=1.0, raw=values, values=values, valid=np.ones(6, bool), geometry=GEOMETRY)


def test_a_listening_controller_shares_and_hears():
    a = run_of(build_controller("swarm_belief", GEOMETRY, threshold=1.0), 1)
    b = run_of(build_controller("swarm_belief", GEOMETRY, threshold=1.0), 2)
    a.link.readings = {2: (3.5, 0.9)}
    exchange_readings(a, [a, b], frame(), now=1.0)
    assert a.link.sent == [6.0] and a.readings_shared == 1 and b.link.heard == [b"GAS"]
    assert a.readings_heard == {2: 1}
    exchange_readings(a, [a, b], frame(), now=1.05)  # the same reading again: no new evidence
    assert a.readings_heard == {2: 1} and a.readings_shared == 1  # and not shared again within the period


def test_a_vehicle_shares_every_share_period_on_average_whatever_its_control_rate():
    from gasswarm.mavlink.shared_reading import SHARE_PERIOD_S

    for rate_hz in (3.0, 5.0, 7.0, 10.0):
        a = run_of(build_controller("swarm_belief", GEOMETRY, threshold=1.0), 1)
        ticks = np.arange(0.0, 60.0, 1.0 / rate_hz)
        for t in ticks:
            exchange_readings(a, [a], frame(), now=float(t))
        # a period late at most once a tick, never faster than a tick: 120 in 60 s (5 Hz: 100 before)
        assert abs(a.readings_shared - 60.0 / SHARE_PERIOD_S) <= 1, rate_hz
    b = run_of(build_controller("swarm_belief", GEOMETRY, threshold=1.0), 2)
    for t in (0.0, 0.5, 3.0, 3.1, 3.5):  # a silence of 2.5 s (no valid frame): the grid starts again
        exchange_readings(b, [b], frame(), now=t)
    assert b.readings_shared == 4 and b.shared_s == 3.5


def test_a_controller_on_its_own_sensors_shares_nothing():
    for name in ("vector_sum", "source_estimator", "surge_cast", "infotaxis"):
        params = {} if name in ("vector_sum", "source_estimator") else {"threshold": 1.0}
        a = run_of(build_controller(name, GEOMETRY, **params), 1)
        b = run_of(build_controller("swarm_belief", GEOMETRY, threshold=1.0), 2)
        a.link.readings = {2: (3.5, 0.9)}
        exchange_readings(a, [a, b], frame(), now=1.0)
        assert a.link.sent == [] and b.link.heard == [] and a.readings_heard == {}, name


def test_a_reading_heard_from_a_vehicle_of_this_bridge_is_placed_where_its_run_saw_it():
    """One bridge for all: the sender's position comes from its own run, looked up by sysid."""
    runs = [run_of(build_controller("swarm_belief", GEOMETRY, threshold=1.0), k) for k in (1, 2, 3)]
    heard = []
    runs[0].controller.hear = lambda sysid, pos, value: heard.append((sysid, list(pos), value))
    runs[0].link.readings = {3: (2.5, 0.9), 7: (9.0, 0.9)}  # 7: no vehicle of this bridge, no peer
    exchange_readings(runs[0], runs, frame(), now=1.0, by_sysid={o.link.sysid: o for o in runs})
    assert heard == [(3, [3.0, 0.0], 2.5)] and runs[0].readings_heard == {3: 1}

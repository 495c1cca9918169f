"""wiring.vehicle_runs: each vehicle's parts as they are built, so a failure part-way leaves
nothing open (the runner closes what it kept; the vehicle that failed closes its own link)."""

import pytest

from gasswarm.bridge import wiring
from gasswarm.config import parse_scenario
from tests.helpers import demo_dict


class FakeLink:
    def __init__(self, name, *args, **kwargs) -> None:
        self.name, self.closed = name, False

    def close(self) -> None:
        self.closed = True


def test_a_vehicle_whose_sensors_fail_closes_its_link_and_the_ones_before_are_kept(monkeypatch, tmp_path):
    cfg = parse_scenario(demo_dict())
    links, arrays = [], []

    def link(*args, **kwargs):
        links.append(FakeLink(*args, **kwargs))
        return links[-1]

    def array(cfg, vcfg, *args):
        if vcfg.name == "bravo":
            raise OSError("CAN channel can1: no such device")
        arrays.append(vcfg.name)
        return object()

    monkeypatch.setattr(wiring, "MavlinkVehicle", link)
    monkeypatch.setattr(wiring, "sensor_array", array)
    kept = []
    conns = [(f"tcp:127.0.0.1:{5760 + 10 * i}", v.sysid) for i, v in enumerate(cfg.vehicles)]
    with pytest.raises(OSError, match="can1"):
        for run, _ in wiring.vehicle_runs(cfg, conns, None, None, None, tmp_path, None, None, print):
            kept.append(run)
    assert [r.name for r in kept] == ["alpha"] and not links[0].closed  # the runner's to close
    assert [lk.name for lk in links] == ["alpha", "bravo"] and links[1].closed  # bravo's own: closed here

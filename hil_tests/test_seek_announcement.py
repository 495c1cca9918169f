"""A bridge announces a seek that ended at the source (one bridge per drone, issue 26): over a
real socket to the mock, NAMED_VALUE_INT "SEEK" from the vehicle's companion computer, at once
and every SEEK_PERIOD_S; an outcome away from the source is not announced."""

import time

import numpy as np

from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN, MockAutopilot
from gasswarm.autopilots.mock.options import MockOptions
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.core.clock import ScaledClock
from gasswarm.mavlink.shared_reading import COMPANION_COMPID, SEEK_PERIOD_S, SEEK_STATES, is_seek_state
from gasswarm.mavlink.tlog import TlogWriter, read_tlog
from hil_tests.conftest import free_base_port


def test_a_seek_that_ended_at_the_source_is_announced_until_the_link_closes(tmp_path):
    speedup = 10.0
    with MockAutopilot(1, MockOptions(speedup=speedup, base_port=free_base_port(1, "tcp"), ekf_ready_s=0.0)) as mock:
        tlog = TlogWriter(tmp_path / "v.tlog")
        link = MavlinkVehicle("v", mock.ports[0].connection, 1, DEFAULT_ORIGIN, ScaledClock(speedup),
                              log=lambda m: None, tlog=tlog)
        link.connect()
        link.announce_seek("no_progress")  # not at the source: nothing
        time.sleep(3 * SEEK_PERIOD_S / speedup)
        assert seek_frames(tmp_path / "v.tlog") == []
        link.announce_seek("source_found")
        deadline = time.monotonic() + 20.0  # wall: bounded, generous for a loaded machine
        while len(seek_frames(tmp_path / "v.tlog")) < 4 and time.monotonic() < deadline:
            time.sleep(0.05)
        link.announce_seek("")  # flying home: no more
        time.sleep(0.05)
        ended = len(seek_frames(tmp_path / "v.tlog"))
        time.sleep(3 * SEEK_PERIOD_S / speedup)
        link.close()
    seen = seek_frames(tmp_path / "v.tlog")
    assert len(seen) >= 4 and {m[:3] for m in seen} == {(1, COMPANION_COMPID, SEEK_STATES["source_found"])}, seen
    assert len(seen) <= ended + 1  # none after the announcement ended (one in flight at most)
    gaps_s = np.diff([m[3] for m in seen]) * speedup  # the tlog's wall times, in the vehicle's seconds
    assert np.all(gaps_s > 0.8 * SEEK_PERIOD_S), gaps_s  # never faster than every SEEK_PERIOD_S


def seek_frames(path):
    return [(m.get_srcSystem(), m.get_srcComponent(), m.value, m._timestamp) for m in read_tlog(path)
            if m.get_type() == "NAMED_VALUE_INT" and is_seek_state(m)]

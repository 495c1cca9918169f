"""A bridge announces a seek that ended at the source (one bridge per drone, issue 26): over a
real socket to the mock, NAMED_VALUE_INT "SEEK" from the vehicle's companion computer, at once
and every SEEK_PERIOD_S; an outcome away from the source is not announced."""

import time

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
        link.announce_seek("source_found")
        time.sleep(3.5 * SEEK_PERIOD_S / speedup)
        link.close()
    seen = [(m.get_srcSystem(), m.get_srcComponent(), m.value) for m in read_tlog(tmp_path / "v.tlog")
            if m.get_type() == "NAMED_VALUE_INT" and is_seek_state(m)]
    # at once, then every second of the vehicle's time (3.5 s: 4, a loaded machine's timer may
    # be late for the last)
    assert seen[0] == (1, COMPANION_COMPID, SEEK_STATES["source_found"]) and 3 <= len(seen) <= 5, seen
    assert len(set(seen)) == 1

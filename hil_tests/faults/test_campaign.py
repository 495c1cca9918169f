"""The fault campaign as tests: each fault flies the demo on the mock autopilot (its own
process, real loopback sockets) and must end as expected, with no safety violation and no
log line lost. `python -m hil_tests.faults.campaign` prints the same cases as a table."""

import pytest

from gasswarm.bridge.mission import AT_SOURCE
from hil_tests.conftest import free_base_port
from hil_tests.faults.campaign import cases, fly


@pytest.mark.timeout(400)
@pytest.mark.parametrize("fault,flavour", cases(), ids=[f"{f.name}-{fl}" for f, fl in cases()])
def test_demo_survives_the_fault(tmp_path, fault, flavour):
    transport = "tcp" if flavour == "ardupilot" else "udp"
    row = fly(fault, flavour, tmp_path, free_base_port(3, transport))
    said = "\n".join(row["messages"])
    assert row["log_lines_lost"] == 0 and row["mock_errors"] == 0
    assert row["safety_violations"] == 0, said
    assert row["reached"] == fault.reach, said
    for vehicle, outcome in row["outcomes"].items():
        expected = fault.outcomes.get(vehicle)
        assert (outcome in AT_SOURCE) if expected is None else outcome == expected, said
    if fault.reach == 0:  # refused up front: every vehicle says why, none took off
        assert all("MAV_RESULT_DENIED" in e for e in row["errors"].values()) and len(row["errors"]) == 3
    else:
        assert row["errors"] == {}, said
    if "link drop" in fault.name:
        assert row["link_losses"] >= 1 and "link back after" in said
    if flavour == "px4" and "link drop" in fault.name:
        assert "re-entering OFFBOARD" in said  # PX4 fell back to HOLD; the bridge took it back

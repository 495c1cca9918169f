import pytest

from gasswarm.mavlink.flavours import ARDUPILOT, PX4, flavour_for_autopilot
from gasswarm.mavlink.dialect import mavlink


def test_px4_custom_mode_bits():
    assert PX4.modes["OFFBOARD"] == 6 << 16
    assert PX4.modes["HOLD"] == (4 << 16) | (3 << 24)
    assert PX4.mode_params("HOLD") == (1.0, 4.0, 3.0)
    assert PX4.mode_from_params(6, 0) == "OFFBOARD"


def test_ardupilot_mode_numbers():
    assert ARDUPILOT.modes["GUIDED"] == 4 and ARDUPILOT.modes["LAND"] == 9
    assert ARDUPILOT.mode_params("GUIDED") == (1.0, 4.0, 0.0)
    assert ARDUPILOT.mode_name(17) == "BRAKE" and ARDUPILOT.mode_name(99) == "MODE(99)"


@pytest.mark.parametrize("autopilot, flavour", [(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, ARDUPILOT),
                                                (mavlink.MAV_AUTOPILOT_PX4, PX4),
                                                (mavlink.MAV_AUTOPILOT_GENERIC, None)])
def test_flavour_detection(autopilot, flavour):
    assert flavour_for_autopilot(autopilot) is flavour


def test_nan_mode_params_are_unknown():
    assert PX4.mode_from_params(float("nan"), 0) is None

"""Interop: MAVSDK (an independent MAVLink implementation, C++) flies the PX4-flavoured mock.

If our mock only agreed with our own adapter, both could share one misreading of MAVLink.
MAVSDK discovers the system, reads its position, arms, starts offboard with a velocity
setpoint, and the position it reports moves the commanded way.
"""

import math
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.offboard import Offboard, VelocityNedYaw  # noqa: E402
from mavsdk.plugins.telemetry import Telemetry  # noqa: E402

from gasswarm.core.local_frame import LocalFrame  # noqa: E402

SPEEDUP = 2.0


def wait_for(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"{what} not seen within {timeout_s} s")


def test_mavsdk_flies_the_px4_mock_offboard(mock_factory):
    mock = mock_factory("px4", speedup=SPEEDUP, ekf_ready_s=0.5)
    port = mock.ports[0].connection.rsplit(":", 1)[1]
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
        system = sdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK did not discover the mock"
        assert system.get_system_id() == 1
        telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)

        p0 = wait_for(lambda: (lambda p: p if not math.isnan(p.latitude_deg) else None)(telemetry.position()),
                      5.0, "a position")
        home = mock.vehicles[0].home
        assert p0.latitude_deg == pytest.approx(home.lat_deg, abs=1e-6)
        assert p0.longitude_deg == pytest.approx(home.lon_deg, abs=1e-6)

        action.arm()
        wait_for(telemetry.armed, 5.0, "armed")
        offboard.set_velocity_ned(VelocityNedYaw(1.0, -0.5, -1.0, 0.0))  # north, west, up
        time.sleep(1.5 / SPEEDUP + 0.3)  # PX4 wants the stream for > 1 s before OFFBOARD
        offboard.start()
        assert offboard.is_active()
        time.sleep(4.0 / SPEEDUP)
        p1 = telemetry.position()
        north, east, down = LocalFrame(p0.latitude_deg, p0.longitude_deg, p0.absolute_altitude_m).to_ned(
            p1.latitude_deg, p1.longitude_deg, p1.absolute_altitude_m)
        assert north > 2.0 and east < -1.0 and down < -2.0
        assert abs(east / north + 0.5) < 0.1  # the commanded direction
        assert mock.vehicles[0].mode == "OFFBOARD"
    finally:
        sdk.destroy()

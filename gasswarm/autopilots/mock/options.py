"""MockOptions: how the mock autopilot serves its vehicles, defined once.

The scenario YAML (`autopilot: {kind: mock, ...}`), the flags of `gasswarm mock-autopilot` and
the child process the runner starts all take these fields, with these defaults and bounds; the
vehicles' own defaults (arming delay) come from MockVehicleParams.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from gasswarm.autopilots.link_faults import LinkFaults
from gasswarm.autopilots.mock.types import MockVehicleParams

_VEHICLE = MockVehicleParams()


class MockOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    flavour: Literal["ardupilot", "px4"] = "ardupilot"
    speedup: float = Field(1.0, gt=0, le=100, description="sim seconds per wall second")
    transport: Literal["tcp", "udp"] | None = Field(
        None, description="default: tcp for ardupilot (5760 + 10 i), udp for px4 (to 14540 + i)")
    base_port: int | None = Field(None, ge=1024, le=65000, description="the first vehicle's port")
    ekf_ready_s: float = Field(_VEHICLE.ekf_ready_s, ge=0, description="arming refused until then (sim s)")
    gcs_failsafe: Literal["default", "off", "rtl", "land"] = Field(
        _VEHICLE.gcs_failsafe, description="GCS failsafe (FS_GCS_ENABLE / NAV_DLL_ACT) when the GCS heartbeat "
                                           "stops in flight; default: as shipped, off on ArduPilot, rtl after 10 s "
                                           "on PX4 (multicopter airframes set NAV_DLL_ACT 2)")
    gcs_timeout_s: Annotated[float, Field(gt=0)] | None = Field(
        _VEHICLE.gcs_timeout_s, description="GCS heartbeat silence that trips it (sim s; unset: FS_GCS_TIMEOUT 5 / "
                                            "COM_DL_LOSS_T 10)")
    response: Literal["ideal", "sitl"] = Field(
        _VEHICLE.response, description="how vehicles answer a velocity setpoint: ideally (quick, no dead time), or "
                                       "as the flavour's SITL does (fitted: autopilots/dynamics.py)")
    faults: LinkFaults = LinkFaults()  # fault injection (autopilots/link_faults.py)

    def vehicle_params(self) -> MockVehicleParams:
        """The vehicles' parameters: MockVehicleParams with these options."""
        return replace(_VEHICLE, ekf_ready_s=self.ekf_ready_s, gcs_failsafe=self.gcs_failsafe,
                       gcs_timeout_s=self.gcs_timeout_s, response=self.response)

"""Which autopilots fly the vehicles: the mock, SITL started by the runner, or external ones."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

from gasswarm.config.base import ConfigError, PositiveFloat, Strict
from gasswarm.autopilots.mock.options import MockOptions


class MockAutopilotConfig(MockOptions):
    """The runner starts the mock autopilot itself, one socket per vehicle; the options and
    their defaults are MockOptions' (autopilots/mock/options.py)."""

    kind: Literal["mock"]

    def options(self) -> MockOptions:
        return MockOptions(**self.model_dump(exclude={"kind"}))


class ExternalAutopilotConfig(Strict):
    """Autopilots the user started (SITL or real); `speedup` must equal SITL's SIM_SPEEDUP."""

    kind: Literal["external"]
    speedup: float = Field(1.0, gt=0, le=100)


class SitlAutopilotConfig(Strict):
    """Real autopilots in software, started by the runner: one ArduCopter SITL or PX4 SIH instance
    per vehicle at its start_ne_m, stopped at the end, console logs in the run directory."""

    kind: Literal["sitl"]
    flavour: Literal["ardupilot", "px4"]
    # the executable; unset: $ARDUPILOT_SITL / $PX4_SITL, then arducopter / px4 on PATH
    binary: str | None = None
    # ArduPilot: the parameter defaults file (its Tools/autotest/default_params/copter.parm);
    # unset: $ARDUPILOT_SITL_DEFAULTS, then a copter.parm beside the binary, if any
    defaults: str | None = None
    # PX4: the ROMFS folder (etc/ of a px4_sitl build); unset: $PX4_SITL_ETC, then ../etc of the binary
    etc: str | None = None
    model: str | None = None  # ArduPilot --model (default "+"), PX4_SIM_MODEL (default sihsim_quadx)
    speedup: float = Field(1.0, gt=0, le=20)  # ArduPilot --speedup, PX4_SIM_SPEED_FACTOR
    instance_base: int = Field(0, ge=0, le=50)  # ArduPilot: first -I (ports 5760 + 10 i)
    ready_timeout_s: PositiveFloat = 60.0  # wall seconds for each instance to start serving

    def build(self, names, sysids, homes, log_dir):
        """The SitlSwarm for these vehicles; ConfigError when a binary or file is missing."""
        import os

        from gasswarm.autopilots.sitl import SitlError, SitlSwarm, find_binary, plan_instances

        try:
            binary = find_binary(self.flavour, self.binary)
            defaults = etc = None
            if self.flavour == "ardupilot":
                given = self.defaults or os.environ.get("ARDUPILOT_SITL_DEFAULTS")
                defaults = Path(given) if given else binary.parent / "copter.parm"
                if not defaults.is_file():
                    if given:
                        raise SitlError(f"autopilot.defaults: {given!r} is not a file")
                    defaults = None
            else:
                given = self.etc or os.environ.get("PX4_SITL_ETC")
                etc = Path(given) if given else None
            instances = plan_instances(self.flavour, names, sysids, homes, self.instance_base)
            return SitlSwarm(self.flavour, binary, instances, self.speedup, log_dir, defaults, etc,
                             self.ready_timeout_s, self.model)
        except SitlError as e:
            raise ConfigError(str(e)) from None

"""The `gcs:` section: ground stations beside the bridge (bridge/gcs_relay.py)."""

from __future__ import annotations

import re

from pydantic import Field, field_validator

from gasswarm.config.base import Strict

OUTPUT = re.compile(r"^(udpout|udpin):[A-Za-z0-9.\-]+:\d{1,5}$")


class GcsConfig(Strict):
    outputs: list[str] = Field(default_factory=list, description=(
        "where a GCS listens or calls in: udpout:HOST:PORT (QGroundControl and MAVProxy listen on "
        "udpin 14550 by default) or udpin:HOST:PORT (the GCS sends first); every vehicle's telemetry "
        "goes to each, and what a GCS sends goes to the vehicle it addresses"))

    @field_validator("outputs")
    @classmethod
    def _connection_strings(cls, outputs: list[str]) -> list[str]:
        for out in outputs:
            if not OUTPUT.match(out) or not 0 < int(out.rsplit(":", 1)[1]) < 65536:
                raise ValueError(f"{out!r} is not udpout:HOST:PORT or udpin:HOST:PORT (a port 1-65535)")
        return outputs

"""The `gcs:` section: ground stations beside the bridge (bridge/gcs/relay.py), and who may
command the vehicles through it."""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, field_validator

from gasswarm.config.base import PositiveFloat, Strict
from gasswarm.config.vehicle import SigningConfig
from gasswarm.core.address_list import parse_address
from gasswarm.mavlink.gcs_messages import DEFAULT_GROUPS

OUTPUT = re.compile(r"^(udpout|udpin):[A-Za-z0-9.\-]+:\d{1,5}$")


class GcsConfig(Strict):
    outputs: list[str] = Field(default_factory=list, description=(
        "where a GCS listens or calls in: udpout:HOST:PORT (QGroundControl and MAVProxy listen on "
        "udpin 14550 by default) or udpin:HOST:PORT (the GCS sends first); every vehicle's telemetry "
        "goes to each admitted GCS, and what a GCS may send goes to the vehicle it addresses"))
    # who may send commands: signed (a MAVLink 2 signature of gcs.signing's key on every frame,
    # from allow_from's addresses too when it lists any; the default when the vehicles' links
    # are signed, and the only choice then) or address (unsigned setups: the addresses in
    # allow_from, and each udpout output's own GCS)
    auth: Literal["signed", "address"] | None = None
    signing: SigningConfig | None = None
    allow_from: list[str] = Field(default_factory=list, description=(
        "address auth: where ground stations send from: ADDRESS, ADDRESS:PORT or a network A.B.C.D/N; "
        "no wildcard unless written (0.0.0.0/0 admits anyone who can reach the port)"))
    # what a GCS may send: a change to a takeover mode (Flavour.takeover_modes), LAND, RTL; arm
    # and disarm (never forced) only when listed
    forward: list[Literal["mode", "land", "rtl", "arm", "disarm"]] = Field(default_factory=lambda: list(DEFAULT_GROUPS))
    max_clients: int = Field(4, ge=1, le=32)  # per udpin output
    client_timeout_s: PositiveFloat = 10.0  # a udpin GCS silent this long (wall s) is dropped
    rate_hz: float = Field(20.0, gt=0, le=1000)  # frames (not datagrams) a second from one GCS at most

    @field_validator("outputs")
    @classmethod
    def _connection_strings(cls, outputs: list[str]) -> list[str]:
        for out in outputs:
            if not OUTPUT.match(out) or not 0 < int(out.rsplit(":", 1)[1]) < 65536:
                raise ValueError(f"{out!r} is not udpout:HOST:PORT or udpin:HOST:PORT (a port 1-65535)")
        return outputs

    @field_validator("allow_from")
    @classmethod
    def _addresses(cls, entries: list[str]) -> list[str]:
        for e in entries:
            parse_address(e)  # ValueError names it
        return entries

    def resolved_auth(self, links_signed: bool) -> str:
        return self.auth or ("signed" if links_signed else "address")

    def check(self, links_signed: bool) -> None:
        """The cross-field rules (ValueError naming the field): what the links' signing allows."""
        if not self.outputs:
            return
        auth = self.resolved_auth(links_signed)
        if auth == "signed" and self.signing is None:
            raise ValueError("gcs.signing: required with signed auth (the default when the vehicles' links are "
                             "signed): the key your ground station signs with, e.g. MAVProxy's `signing setup "
                             "PASSPHRASE`")
        if auth == "address" and links_signed:
            raise ValueError("gcs.auth: 'address' with signed vehicle links would put unsigned commands onto "
                             "signed links; use signed auth (gcs.signing)")
        if auth == "address" and any(o.startswith("udpin:") for o in self.outputs) and not self.allow_from:
            raise ValueError("gcs.allow_from: required with a udpin output on unsigned links: the addresses your "
                             "ground stations send from (no wildcard by default)")

"""One vehicle of the swarm: its MAVLink identity, start, CAN board and signing."""

from __future__ import annotations


from pydantic import Field, model_validator

from gasswarm.config.base import NEPoint, Strict
from gasswarm.mavlink.dialect import signing_key


class SigningConfig(Strict):
    """MAVLink 2 signing with this vehicle: one of key_hex (64 hex digits) or passphrase."""

    key_hex: str | None = Field(None, pattern=r"^[0-9a-fA-F]{64}$")
    passphrase: str | None = Field(None, min_length=8)

    @model_validator(mode="after")
    def _one(self) -> "SigningConfig":
        if (self.key_hex is None) == (self.passphrase is None):
            raise ValueError("give exactly one of key_hex (64 hex digits) or passphrase (8 characters or more)")
        return self

    def key(self) -> bytes:
        return signing_key(self.key_hex, self.passphrase)


class VehicleConfig(Strict):
    name: str = Field(min_length=1, max_length=32)
    sysid: int = Field(1, ge=1, le=254)
    connection: str | None = None  # pymavlink connection string; set by the runner for the mock
    start_ne_m: NEPoint | None = None  # spawn position on the mock autopilot
    can_node_id: int | None = Field(None, ge=0, le=127)  # this vehicle's sensor board, if not sensors.node_id
    can_channel: str | int | None = None  # this vehicle's CAN channel, if not sensors.bus.channel
    signing: SigningConfig | None = None
    # a plugin sensor board's params for this vehicle (its port, its address), over sensors.params
    sensor_params: dict = Field(default_factory=dict)


class PeerConfig(Strict):
    """A vehicle of the swarm that another bridge flies (one bridge per drone): heard on this
    bridge's links through the router that joins the drones' links, kept clear of, its shared
    readings used. Only the peers named here are heard; with signing, each by its own key."""

    name: str = Field(min_length=1, max_length=32)
    sysid: int = Field(ge=1, le=254)
    signing: SigningConfig | None = None

"""The site map: what stands where the swarm flies, in the shared NE frame (metres)."""

from __future__ import annotations

from pydantic import Field, field_validator

from gasswarm.config.base import Strict
from gasswarm.core.walls import Walls


class SiteConfig(Strict):
    """`walls_ne_m`: [n0, e0, n1, e1] segments (a wall, a fence line, a building's side) no
    vehicle may fly through: the safety envelope keeps every vehicle more than
    safety.wall_clearance_m off each, sliding along it, and a simulated puff plume's air goes
    round them."""

    walls_ne_m: list[tuple[float, float, float, float]] = Field(default_factory=list)

    @field_validator("walls_ne_m")
    @classmethod
    def _segments(cls, walls):
        Walls(tuple(tuple(w) for w in walls))  # ValueError: wall k, not finite or of no length
        return walls

    def build(self) -> Walls | None:
        return Walls(tuple(tuple(w) for w in self.walls_ne_m)) if self.walls_ne_m else None

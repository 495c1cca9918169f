"""A vehicle's mission: the phases the runner takes it through, and the outcomes that end its
controlled flight (a seek, or the flight home)."""

from __future__ import annotations

from enum import Enum


class Phase(str, Enum):
    """Where a vehicle is in its mission; compares and prints as its name ("take-off")."""

    WAITING = "waiting"
    CONNECTING = "connecting"
    TAKE_OFF = "take-off"
    SEEKING = "seeking"
    HOVERING = "hovering"  # at the source, until every seek has ended (flight.on_source hover)
    RETURNING = "returning"  # flown home by the bridge, or by the autopilot's RTL
    LANDING = "landing"
    LANDED = "landed"
    HANDED_OVER = "handed over"  # the autopilot (or its pilot) has it
    LOST = "lost"  # link lost for good: left to its own failsafe
    FAILED = "failed"

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


BEFORE_FLIGHT = (Phase.WAITING, Phase.CONNECTING, Phase.TAKE_OFF)
# flown by the bridge: a peer the others slide past rather than one that holds its spot
FLOWN_BY_US = (Phase.SEEKING, Phase.RETURNING)

# outcomes after which the bridge leaves the vehicle to its autopilot (no land command)
HANDED_OVER = ("disarmed", "autopilot_failsafe", "mode_changed")
# a seek that ended at the source: found it, or held off at the stand-off of a vehicle there
AT_SOURCE = ("source_found", "held_off")

"""Reading sharing: each vehicle's level to the others, and theirs to its controller.

A vehicle shares its level (its highest valid reading) every SHARE_PERIOD_S as a
NAMED_VALUE_FLOAT; its controller hears what the others shared, with where each of them was
(its position report: heard on the link with one bridge per drone, from its own run with one
bridge for all). Only a controller that listens (`listens`: it uses obs.shared, their readings
or their positions) takes part.
"""

from __future__ import annotations

import math

from gasswarm.bridge.vehicle_run import VehicleRun
from gasswarm.core.sensor_frame import SensorFrame
from gasswarm.mavlink.shared_reading import SHARE_PERIOD_S


def exchange_readings(r: VehicleRun, runs: list[VehicleRun], frame: SensorFrame, now: float) -> None:
    if not getattr(r.controller, "listens", False):
        return
    if now - r.shared_s >= SHARE_PERIOD_S and frame.valid.any():
        r.shared_s = now
        buf = r.link.share_reading(float(frame.values[frame.valid].max()))
        if buf is not None:
            r.readings_shared += 1
            for other in runs:  # the vehicles this bridge flies hear it at once
                if other is not r:
                    other.link.hear_shared(buf)
    heard = r.link.peer_readings()
    peers = r.link.peers()
    for sysid, (value, when) in heard.items():
        if when <= r.heard_s.get(sysid, -math.inf):
            continue
        r.heard_s[sysid] = when
        pos = peers[sysid].state.pos_ne_m if sysid in peers else next(
            (o.last_state.pos_ne_m for o in runs if o.link.sysid == sysid and o.last_state is not None), None)
        if pos is not None:
            r.controller.hear(sysid, pos[:2], value)
            r.readings_heard[sysid] = r.readings_heard.get(sysid, 0) + 1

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


def exchange_readings(r: VehicleRun, runs: list[VehicleRun], frame: SensorFrame, now: float,
                      by_sysid: dict[int, VehicleRun] | None = None) -> None:
    """by_sysid: the runs by their vehicle's sysid (built from `runs` if not given): a dict, not a
    scan of the runs for each reading heard (2,500 scans a tick at 50 vehicles)."""
    if not getattr(r.controller, "listens", False):
        return
    if now - r.shared_s >= SHARE_PERIOD_S and frame.valid.any():
        # on a grid of SHARE_PERIOD_S (a tick late, the next one early), not a period from the
        # tick that shared: at 5 Hz control that was every third tick, 0.6 s
        due = r.shared_s + SHARE_PERIOD_S
        r.shared_s = due if now - due < SHARE_PERIOD_S else now
        buf = r.link.share_reading(float(frame.values[frame.valid].max()))
        if buf is not None:
            r.readings_shared += 1
            for other in runs:  # the vehicles this bridge flies hear it at once
                if other is not r:
                    other.link.hear_shared(buf)
    heard = r.link.peer_readings()
    peers = r.link.peers()
    if by_sysid is None:
        by_sysid = {o.link.sysid: o for o in runs}
    for sysid, (value, when) in heard.items():
        if when <= r.heard_s.get(sysid, -math.inf):
            continue
        r.heard_s[sysid] = when
        if sysid in peers:  # one bridge per drone: where its position report puts it
            pos = peers[sysid].state.pos_ne_m
        else:  # one bridge for all: where its own run last saw it
            own = by_sysid.get(sysid)
            pos = None if own is None or own.last_state is None else own.last_state.pos_ne_m
        if pos is not None:
            r.controller.hear(sysid, pos[:2], value)
            r.readings_heard[sysid] = r.readings_heard.get(sysid, 0) + 1

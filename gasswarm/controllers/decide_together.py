"""decide_together: many vehicles' controllers decided in one call, those alike (equal
`batch_key`) in one batched computation: the bridge's numpy cost per decision is mostly per
call, not per vehicle (vector-sum on one robot: ~250 us; a row of a hundred: a few us)."""

from __future__ import annotations

from gasswarm.controllers.base import Controller
from gasswarm.core.command import Command
from gasswarm.core.sensor_frame import SensorFrame
from gasswarm.core.vehicle_state import VehicleState


def decide_together(controllers: list[Controller], frames: list[SensorFrame], states: list[VehicleState]) -> list:
    """decide(frame, state) of each controller: a Command each, or the exception its decision
    raised (its vehicle's alone). The same commands as deciding each in turn (to rounding: a
    batch with a sensor out anywhere fits every row's gradient), and each controller left as
    its own decide leaves it. A controller asked twice in one call is asked in turn, as are the
    others of its kind."""
    out: list = [None] * len(controllers)
    groups: dict = {}
    for k, c in enumerate(controllers):
        try:
            key = batch_key(c)
            if key is not None:
                groups.setdefault(key, []).append(k)  # an unhashable key raises here: its own
        except Exception as e:  # noqa: BLE001 - its vehicle's to handle
            out[k] = e
            continue
        if key is None:
            out[k] = decide_alone(c, frames[k], states[k])
    for ks in groups.values():
        if len(ks) == 1 or len({id(controllers[k]) for k in ks}) < len(ks):
            for k in ks:
                out[k] = decide_alone(controllers[k], frames[k], states[k])
            continue
        try:
            got = list(controllers[ks[0]].decide_group([controllers[k] for k in ks], [frames[k] for k in ks],
                                                       [states[k] for k in ks]))
            if len(got) != len(ks):
                raise RuntimeError(f"{type(controllers[ks[0]]).__name__}.decide_group answered {len(got)} of {len(ks)}")
        except Exception as e:  # noqa: BLE001 - a fault of the group's own code: its vehicles', not the others'
            got = [e] * len(ks)
        for k, cmd in zip(ks, got):
            out[k] = cmd
    return out


def batch_key(controller):
    """Its batch_key(); None for a controller that has none (a plugin's need not subclass ours)."""
    key = getattr(controller, "batch_key", None)
    return None if key is None else key()


def decide_alone(c: Controller, frame: SensorFrame, state: VehicleState) -> Command | Exception:
    """c.decide(frame, state), or the exception it raised (its vehicle's to handle)."""
    try:
        return c.decide(frame, state)
    except Exception as e:  # noqa: BLE001 - its vehicle's to handle
        return e

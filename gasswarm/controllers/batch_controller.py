"""BatchController: a controller written once for E x R robots (decide_batch), flown on one
vehicle by the same code (decide), as the simulator's batches and the live bridge need: the one
one-vehicle wrapper of every batch-capable controller.

decide() turns the vehicle's frame and state into a (1, 1) BatchObservation: its readings (and
per-sensor distances, if the array gives them), its heading, its velocity, its anemometer's wind
(frame.wind_ne_mps) and what it has heard from the other vehicles (`hear`, fed by the bridge
from the peers' NAMED_VALUE_FLOAT readings and positions).
"""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from gasswarm.controllers.base import Controller
from gasswarm.controllers.decide_together import decide_alone
from gasswarm.core.batch import BatchCommand, BatchObservation, SharedReadings
from gasswarm.core.command import Command
from gasswarm.core.sensor_frame import SensorFrame
from gasswarm.core.vehicle_state import VehicleState

FIRST_DT_S = 0.1  # decide(): the tick length before two frames give one (the bridge's 10 Hz)


class BatchController(Controller):
    first_dt_s = FIRST_DT_S  # an instance may set its own (a simulator stepping 1 s)
    # True: the controller uses the others' shared readings (obs.shared), so the bridge shares
    # this vehicle's level and feeds it theirs (`hear`); False: it flies on its own sensors only
    listens = False

    def __init__(self) -> None:
        self._last_time_s: float | None = None
        self._heard: dict[int, tuple[np.ndarray, float, bool]] = {}

    @abstractmethod
    def decide_batch(self, obs: BatchObservation) -> BatchCommand: ...

    def reset(self) -> None:
        self._last_time_s = None
        self._heard = {}

    def hear(self, peer_id: int, pos_ne_m, value: float) -> None:
        """A reading another vehicle shared (its position, its level), evidence at the next tick;
        one that is not a finite level at a finite place is no evidence (a NaN from 200 spoofed
        peers once sent a target 190 m outside the search area)."""
        pos = np.asarray(pos_ne_m, dtype=float)
        if pos.shape != (2,) or not (np.all(np.isfinite(pos)) and np.isfinite(value) and value >= 0):
            return
        self._heard[int(peer_id)] = (pos, float(value), True)

    def _shared(self) -> SharedReadings | None:
        if not self._heard:
            return None
        items = list(self._heard.values())
        pos = np.array([[[p for p, _, _ in items]]])
        value = np.array([[[v for _, v, _ in items]]])
        fresh = np.array([[[f for _, _, f in items]]])
        self._heard = {k: (p, v, False) for k, (p, v, _) in self._heard.items()}
        return SharedReadings(pos, value, fresh)

    def decide(self, frame: SensorFrame, state: VehicleState) -> Command:
        dt = self._tick_s(frame, state)
        if dt is None:
            return Command.stop("no heading: holding")
        self._last_time_s = frame.time_s
        wind = None if frame.wind_ne_mps is None else np.asarray(frame.wind_ne_mps, dtype=float)[None, None]
        distances = frame.distance_m if frame.distance_m is not None and np.isfinite(frame.distance_m).all() else None
        obs = BatchObservation(frame.values[None, None], frame.valid[None, None],
                               frame.geometry.rotate_to_ned(state.yaw_rad)[None, None],
                               np.asarray(state.pos_ne_m, dtype=float)[None, None], dt,
                               None if distances is None else distances[None, None], wind_ne_mps=wind,
                               shared=self._shared(),
                               vel_ne_mps=np.asarray(state.vel_ned_mps[:2], dtype=float)[None, None],
                               yaw_rad=np.array([[float(state.yaw_rad)]]))
        return self._command(self.decide_batch(obs), 0)

    def _tick_s(self, frame: SensorFrame, state: VehicleState) -> float | None:
        """This tick's length (s), or None without a heading (no decision: it holds)."""
        if not np.isfinite(state.yaw_rad):
            return None
        if self._last_time_s is not None and frame.time_s < self._last_time_s:
            self.reset()  # time ran backwards: a new flight
        return self.first_dt_s if self._last_time_s is None else max(frame.time_s - self._last_time_s, 1e-3)

    def _command(self, cmd: BatchCommand, row: int) -> Command:
        """Robot `row` of a (1, R) BatchCommand, decided by this controller, as its Command."""
        found = self.found()
        if found:
            return Command.stop(found, done=True, outcome="source_found")
        if cmd.hold[0, row]:
            return Command.stop(self.describe())
        v = cmd.vel_ne_mps[0, row]
        return Command(vel_ne_mps=(float(v[0]), float(v[1])), reason=self.describe())

    @classmethod
    def decide_rows(cls, controllers: list["BatchController"], obs: BatchObservation, dt_s: list[float]) -> BatchCommand:
        """What a class whose batch_key is not None gives: decide_batch of each one-vehicle
        controller on its row of the (1, R) obs (readings, validity, basis, position, velocity,
        heading: nothing else is in it) after a tick of dt_s[i], each left as its own decide
        leaves it, and none changed if it raises."""
        raise NotImplementedError(f"{cls.__name__} has no decide_rows")

    def decide_group(self, controllers: list["BatchController"], frames: list[SensorFrame],
                     states: list[VehicleState]) -> list:
        """decide() of each (controller, frame, state), those with a heading in one decide_rows;
        a Command each, or the exception its own decide raised (if deciding them together fails,
        each is decided alone: an error is its vehicle's only)."""
        out: list = [None] * len(controllers)
        if len({id(c) for c in controllers}) < len(controllers):  # one asked twice (two wrappers of it): in turn
            return [decide_alone(c, f, s) for c, f, s in zip(controllers, frames, states)]
        rows, dts = [], []
        for k, (c, f, s) in enumerate(zip(controllers, frames, states)):
            try:
                dt = c._tick_s(f, s)
            except Exception as e:  # noqa: BLE001 - its vehicle's to handle
                out[k] = e
                continue
            if dt is None:
                out[k] = Command.stop("no heading: holding")
            else:
                rows.append(k)
                dts.append(dt)
        if not rows:
            return out
        try:
            obs = BatchObservation(np.stack([frames[k].values for k in rows])[None],
                                   np.stack([frames[k].valid for k in rows])[None],
                                   np.stack([frames[k].geometry.rotate_to_ned(states[k].yaw_rad) for k in rows])[None],
                                   np.array([states[k].pos_ned_m[:2] for k in rows], dtype=float)[None], dts[0],
                                   vel_ne_mps=np.array([states[k].vel_ned_mps[:2] for k in rows], dtype=float)[None],
                                   yaw_rad=np.array([[states[k].yaw_rad for k in rows]], dtype=float))
            cmd = type(self).decide_rows([controllers[k] for k in rows], obs, dts)
        except Exception:  # noqa: BLE001 - nothing changed yet: each alone, its error its own
            for k in rows:
                out[k] = decide_alone(controllers[k], frames[k], states[k])
            return out
        for j, k in enumerate(rows):
            controllers[k]._last_time_s = frames[k].time_s
            try:
                out[k] = controllers[k]._command(cmd, j)
            except Exception as e:  # noqa: BLE001 - its vehicle's to handle
                out[k] = e
        return out

    def describe(self) -> str:
        """What the (single) vehicle is doing, for its Command's reason."""
        return type(self).__name__

    def found(self) -> str:
        """After a decide_batch: why the (single) vehicle takes itself to be at the source, or ""."""
        return ""


def hits(obs: BatchObservation, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """(level (E, R): the highest valid reading, hit (E, R): level above threshold). A robot
    with no valid sensor has no reading at all: level -inf, and it is no miss either
    (sensing(obs) says which robots can sense)."""
    level = np.where(obs.valid, obs.values, -np.inf).max(axis=-1)
    return level, level > threshold


class HitDetector:
    """Hit or no hit, per robot and tick: the highest valid reading above `threshold`.

    With `mox_decay_s` (a metal-oxide sensor's decay time constant), a reading that falls as
    fast as an unexposed MOX sensor decays is no hit, however high it still is: a TGS2620
    (decay 15.7 s) reads above threshold for seconds after the plume has gone, and those
    late hits send a surge-cast robot upwind of nothing. Falling at more than half the free
    decay rate, dy/dt < -y / (2 mox_decay_s), on the level smoothed over `window_s`, counts
    as unexposed."""

    def __init__(self, threshold: float, mox_decay_s: float | None = None, window_s: float = 1.0) -> None:
        if mox_decay_s is not None and not mox_decay_s > 0:
            raise ValueError(f"mox_decay_s must be > 0 s, got {mox_decay_s}")
        self.threshold, self.mox_decay_s, self.window_s = float(threshold), mox_decay_s, window_s
        self._smooth: np.ndarray | None = None

    def reset(self) -> None:
        self._smooth = None

    def __call__(self, obs: BatchObservation) -> np.ndarray:
        level, hit = hits(obs, self.threshold)
        if self.mox_decay_s is None:
            return hit
        known = np.isfinite(level)
        now = np.where(known, level, 0.0)
        prev = self._smooth
        if prev is None or prev.shape != now.shape:
            self._smooth = now
            return hit
        a = min(obs.dt_s / self.window_s, 1.0)
        self._smooth = np.where(known, (1 - a) * prev + a * now, prev)
        rate = (self._smooth - prev) / obs.dt_s
        return hit & (rate > -0.5 * self._smooth / self.mox_decay_s)


def sensing(obs: BatchObservation) -> np.ndarray:
    """(E, R) bool: at least one valid sensor. A plume tracker without one holds: it cannot
    tell a miss from a dead array."""
    return obs.valid.any(axis=-1)

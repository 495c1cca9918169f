"""How a multirotor's horizontal velocity follows its velocity setpoint: the one response model.

After a dead time `dead_s`, dv/dt = (v_cmd - v) / tau_s, at most `max_accel_mps2`, the
acceleration changing at most `max_jerk_mps3`. Fitted per autopilot against its SITL through
the bridge (bench/mock_vs_sitl.py --fit: command logged -> GLOBAL_POSITION_INT velocity back, a
least-squares grid over three vector-sum flights). The mock autopilot flies it
(autopilots/dynamics.py), the batch simulator flies it (batchsim/simulator.py), and vector-sum's
predictor looks ahead with it (controllers/vector_sum.py): one model, not three.

`VelocityResponse` steps any number of vehicles at once (arrays (..., 2)), so one vehicle in the
mock and ten thousand in the batch simulator run the same arithmetic.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ResponseModel:
    tau_s: float = 0.3
    max_accel_mps2: float = 4.0
    max_jerk_mps3: float | None = None
    dead_s: float = 0.0


# Fitted through the bridge at speed-up 1 (bench/mock_vs_sitl.py --fit; at speed-up 5 the
# bridge's own latency counts five times and ArduCopter fits 0.2 s, 5 m/s^2). ArduCopter 4.7: dead
# 0.1 s, tau 0.5 s; 2.5 m/s^2 and 5 m/s^3 are its WPNAV_ACCEL / PSC_JERK_XY defaults (residual
# 0.058 m/s rms). PX4 SIH: dead 0.1 s, a slow first order (residual 0.200 m/s rms); its best fit
# limits at 1.5 m/s^2, but with tau 1.4 s a 2 m/s step asks for 1.43 m/s^2 at most, so these
# flights cannot tell 1.5 from the 3.0 kept here.
ARDUCOPTER_SITL = ResponseModel(tau_s=0.5, max_accel_mps2=2.5, max_jerk_mps3=5.0, dead_s=0.1)
PX4_SIH = ResponseModel(tau_s=1.4, max_accel_mps2=3.0, max_jerk_mps3=None, dead_s=0.1)
IDEAL = ResponseModel()  # the mock before calibration: quick, no dead time
RESPONSES = {"ardupilot": ARDUCOPTER_SITL, "px4": PX4_SIH, "ideal": IDEAL}
RESPONSE_STEP_S = 0.05  # s: the model is stepped this finely (within a simulator's tick, looking ahead)


class VelocityResponse:
    """The horizontal velocity of `shape` vehicles following their setpoints by `model`."""

    def __init__(self, model: ResponseModel, shape: tuple[int, ...] = ()) -> None:
        self.model = model
        self.vel = np.zeros((*shape, 2))
        self.accel = np.zeros((*shape, 2))
        self._queue: deque = deque()  # (time it takes effect, command) within the dead time
        self._current = np.zeros((*shape, 2))  # the command in effect
        self._t = 0.0

    def hold(self, where: np.ndarray | None = None) -> None:
        """Stop (on the ground): no velocity, no acceleration, nothing queued; `where` (bool
        (...)) for some of them only."""
        if where is None:
            self.vel[...] = 0.0
            self.accel[...] = 0.0
            self._current[...] = 0.0
            self._queue.clear()
            return
        w = np.asarray(where, dtype=bool)[..., None]
        self.vel = np.where(w, 0.0, self.vel)
        self.accel = np.where(w, 0.0, self.accel)
        self._current = np.where(w, 0.0, self._current)
        self._queue = deque((t, np.where(w, 0.0, c)) for t, c in self._queue)

    def idle(self, dt_s: float) -> None:
        """dt_s on the ground: held, nothing queued for when it lifts off."""
        self.hold()
        self._t += dt_s

    def delayed(self, cmd: np.ndarray, dt_s: float) -> np.ndarray:
        """The command as it was dead_s ago (this one queued)."""
        self._t += dt_s
        if self.model.dead_s <= 0:
            self._current = np.asarray(cmd, dtype=float)
            return self._current
        self._queue.append((self._t + self.model.dead_s, np.array(cmd, dtype=float)))
        while self._queue and self._queue[0][0] <= self._t + 1e-9:
            self._current = self._queue.popleft()[1]
        return self._current

    def step(self, cmd_ne_mps: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance by dt_s towards cmd (..., 2); returns the new velocity (..., 2)."""
        self.vel, self.accel = accelerate(self.vel, self.accel, self.delayed(cmd_ne_mps, dt_s), self.model, dt_s)
        return self.vel


def accelerate(vel: np.ndarray, accel: np.ndarray, target: np.ndarray, model: ResponseModel,
               dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One step of the model past its dead time: (velocity, acceleration) after dt_s towards
    `target` (arrays (..., 2)); the arithmetic of the mock, the batch simulator and the look-ahead.
    Few numpy calls: the look-ahead steps it 14 times a tick."""
    a = (target - vel) * (1.0 / max(model.tau_s, dt_s))
    a = a * _limit_factor(a, model.max_accel_mps2)
    if model.max_jerk_mps3 is not None:
        change = a - accel
        a = accel + change * _limit_factor(change, model.max_jerk_mps3 * dt_s)
    return vel + a * dt_s, a


def _limit_factor(x: np.ndarray, limit: float) -> np.ndarray:
    """(..., 1): the factor that brings each vector of x (..., 2) to at most `limit` long."""
    size = np.sqrt(np.einsum("...i,...i->...", x, x))[..., None]
    return np.minimum(1.0, limit / np.maximum(size, 1e-12))


def predicted_displacement(vel_ne_mps: np.ndarray, cmd_ne_mps: np.ndarray, horizon_s: float,
                           model: ResponseModel, accel_ne_mps2: np.ndarray | None = None) -> np.ndarray:
    """How far vehicles move in `horizon_s` (m, NE; arrays (..., 2)) by the model: at their
    velocity for its dead time, then answering the command they have been sent, stepped every
    RESPONSE_STEP_S as the simulators step it (the acceleration and jerk limits included: left
    out, the look-ahead takes a turn for quicker than ArduCopter flies it)."""
    v = np.asarray(vel_ne_mps, dtype=float)
    c = np.asarray(cmd_ne_mps, dtype=float)
    a = np.zeros_like(v) if accel_ne_mps2 is None else np.asarray(accel_ne_mps2, dtype=float)
    dead = min(model.dead_s, horizon_s)
    rest = horizon_s - dead
    n = int(np.ceil(rest / RESPONSE_STEP_S - 1e-9))
    if v.size == 2 and c.size == 2:  # one vehicle, as the bridge asks every tick: floats, not arrays
        return np.asarray(_one_displacement(*v.ravel(), *c.ravel(), *a.ravel(), model, dead, rest, n)).reshape(v.shape)
    moved = v * dead
    for _ in range(n):
        v, a = accelerate(v, a, c, model, rest / n)
        moved = moved + v * (rest / n)
    return moved


def _one_displacement(vn: float, ve: float, cn: float, ce: float, an: float, ae: float, model: ResponseModel,
                      dead: float, rest: float, n: int) -> tuple[float, float]:
    """predicted_displacement for one vehicle, with accelerate's arithmetic on floats: numpy
    costs about 20 us a call on arrays of two, and the look-ahead makes 14 of them a tick
    (tests/core/test_response.py holds the two equal to the bit)."""
    mn, me = vn * dead, ve * dead
    dt = rest / n if n else 0.0
    gain = 1.0 / max(model.tau_s, dt)
    jerk = None if model.max_jerk_mps3 is None else model.max_jerk_mps3 * dt
    for _ in range(n):
        wn, we = (cn - vn) * gain, (ce - ve) * gain
        f = min(1.0, model.max_accel_mps2 / max(math.sqrt(wn * wn + we * we), 1e-12))  # as the einsum sums
        wn, we = wn * f, we * f
        if jerk is not None:
            dn, de = wn - an, we - ae
            f = min(1.0, jerk / max(math.sqrt(dn * dn + de * de), 1e-12))
            wn, we = an + dn * f, ae + de * f
        an, ae = wn, we
        vn, ve = vn + an * dt, ve + ae * dt
        mn, me = mn + vn * dt, me + ve * dt
    return mn, me

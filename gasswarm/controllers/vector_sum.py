"""The paper's vector-sum controller (Sect. 3.1, Eq. 1): M = sum_k s_k v_k."""

from __future__ import annotations

import numpy as np

from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.controllers.base import Controller
from gasswarm.core.batch import BatchCommand, BatchObservation
from gasswarm.core.command import Command
from gasswarm.controllers.stopping import StoppingRule

MIN_SENSORS = 3
# |sum v_k| below this fraction of sum |v_k| counts as zero (sensor positions are measured).
BALANCE_TOLERANCE = 1e-3
# det / trace^2 of the valid sensors' second moment below this: they stand in a line (a ring's
# is 1/4; three sensors 1 mm off a line 10 cm long, 1e-4)
COLLINEAR_TOLERANCE = 1e-3


class GeometryError(ValueError):
    """A sensor geometry the vector-sum method cannot use."""


def vector_sum(values: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Eq. 1, M = sum_k s_k v_k, with the mean reading taken out first.

    values (..., N), basis (..., N, 2) -> M (..., 2). For a balanced geometry (sum v_k = 0)
    subtracting the mean changes nothing, so this is Eq. 1 exactly; when sensors drop out and
    the remaining basis no longer sums to zero, it stops the common level from biasing M
    towards sum v_k. Works on batches.
    """
    values = np.asarray(values, dtype=float)
    centred = values - values.mean(axis=-1, keepdims=True)
    return np.einsum("...n,...nk->...k", centred, np.asarray(basis, dtype=float))


def masked_vector_sum(values: np.ndarray, valid: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1's M from the valid sensors only, batched: (..., N), (..., N), (..., N, 2) ->
    (M (..., 2), number of valid sensors (...)).

    The least-squares plane through the valid readings gives the gradient g (a mean-subtracted
    sum over a lopsided subset of a ring bends the heading: 70.9 deg for 60 with one sensor of
    six out); M = C g with C the second moment of the whole array's (centred) basis, which with
    every sensor valid is sum (s_k - mean s) v_k: Eq. 1 for a balanced array, exactly. Fewer
    than 3 valid sensors, or valid sensors in a line, give M = 0 (no direction)."""
    values = np.asarray(values, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    basis = np.asarray(basis, dtype=float)
    if valid.all():
        return _full_vector_sum(values, basis)
    return _fitted_vector_sum(values, valid, basis)


def _fitted_vector_sum(values: np.ndarray, valid: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = valid.astype(float)
    count = w.sum(axis=-1)
    n = np.maximum(count, 1.0)[..., None]
    centre = np.einsum("...n,...nk->...k", w, basis) / n
    x = (basis - centre[..., None, :]) * w[..., None]
    level = np.einsum("...n,...n->...", w, np.where(w > 0, values, 0.0)) / n[..., 0]
    dev = np.where(w > 0, values - level[..., None], 0.0)
    a = np.einsum("...nk,...nl->...kl", x, x)
    b = np.einsum("...nk,...n->...k", x, dev)
    det = a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]
    trace = a[..., 0, 0] + a[..., 1, 1]
    ok = (count >= MIN_SENSORS) & (det > COLLINEAR_TOLERANCE * trace ** 2)
    safe_det = np.where(ok, det, 1.0)
    g = np.stack([a[..., 1, 1] * b[..., 0] - a[..., 0, 1] * b[..., 1],
                  a[..., 0, 0] * b[..., 1] - a[..., 1, 0] * b[..., 0]], axis=-1) / safe_det[..., None]
    full = basis - basis.mean(axis=-2, keepdims=True)
    m = np.einsum("...kl,...l->...k", np.einsum("...nk,...nl->...kl", full, full), g)
    return np.where(ok[..., None], m, 0.0), count


def _full_vector_sum(values: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """masked_vector_sum with every sensor valid, where the fit reduces to Eq. 1 on the centred
    readings: M = C C^-1 X^T dev = sum_k (s_k - mean s)(v_k - mean v). Written in component
    arrays because this is the batch simulator's hot path (about 6x faster than the fit)."""
    # a basis broadcast over robots (stride 0) is centred once, not once per robot
    basis = basis[tuple(slice(0, 1) if st == 0 else slice(None) for st in basis.strides[:-2])]
    bn, be = basis[..., 0], basis[..., 1]
    bn = bn - bn.mean(axis=-1, keepdims=True)
    be = be - be.mean(axis=-1, keepdims=True)
    dev = values - values.mean(axis=-1, keepdims=True)
    m = np.stack([(dev * bn).sum(axis=-1), (dev * be).sum(axis=-1)], axis=-1)
    snn, see, sne = (bn * bn).sum(axis=-1), (be * be).sum(axis=-1), (bn * be).sum(axis=-1)
    count = np.full(values.shape[:-1], float(values.shape[-1]))
    ok = (count >= MIN_SENSORS) & (snn * see - sne * sne > COLLINEAR_TOLERANCE * (snn + see) ** 2)
    return np.where(ok[..., None], m, 0.0), count


def valid_sensors_span(valid: np.ndarray, basis: np.ndarray) -> bool:
    """At least 3 valid sensors, not in a line: a gradient can be fitted."""
    valid = np.asarray(valid, dtype=bool)
    if valid.sum() < MIN_SENSORS:
        return False
    x = basis[valid] - basis[valid].mean(axis=0)
    a = x.T @ x
    return float(np.linalg.det(a)) > COLLINEAR_TOLERANCE * float(np.trace(a)) ** 2


def check_geometry(geometry: SensorGeometry, allow_unbalanced: bool = False) -> None:
    """Raise GeometryError unless the geometry suits the vector-sum method."""
    if geometry.count < MIN_SENSORS:
        raise GeometryError(f"vector-sum needs at least {MIN_SENSORS} sensors, got {geometry.count}")
    scale = np.linalg.norm(geometry.positions_body_m, axis=1).sum()
    if scale == 0:
        raise GeometryError("all sensors sit at the frame centre: no direction can be found")
    imbalance = np.linalg.norm(geometry.basis_sum_m)
    if imbalance > BALANCE_TOLERANCE * scale and not allow_unbalanced:
        sx, sy = geometry.basis_sum_m
        raise GeometryError(
            f"sensor basis vectors sum to ({sx:.3f}, {sy:.3f}) m, not zero; vector-sum then drifts "
            "that way (paper Sect. 3.1). Balance the sensor positions or set "
            "allow_unbalanced_geometry: true")


# How the vehicle answers a velocity setpoint, as the bridge sees it (command out, telemetry
# back), for the prediction: a dead time, then a first-order approach. A first-order fit to
# ArduCopter 4.7 SITL through the bridge (dead 0.3 s, tau 0.5 s); PX4 SIH is slower (tau 1.4 s).
RESPONSE_DEAD_S = 0.3
RESPONSE_TAU_S = 0.5
DEFAULT_SPEED_GAIN_MPS = 1.5  # m/s per unit of |M| (the one default: config takes it)
DEFAULT_LEAD_S = 0.8  # s: where the vehicle will be this far ahead is where the heading is taken
FIELD_WINDOW_S = 1.5
FIELD_MIN_SPREAD_M = 0.2  # positions closer together than this give no field model (hovering)
PREDICTION_MAX_GAIN = 2.0  # the predicted change of M is at most this many times |M|
DEFAULT_TURN_SPEED_FRAC = 0.3  # turning round, the vehicle slows to this fraction of its speed
TURN_MIN_SPEED_FRAC = 0.3  # below this fraction of its speed the vehicle is taken as not moving
DEFAULT_SCALE_TIME_S = 0.8  # s: the field's length scale is covered in at least this long
MIN_SCALE_SPEED_FRAC = 0.1  # the length scale slows the vehicle to this fraction of its speed at most


class LocalField:
    """M near the vehicle as a linear function of position, M(p) = M0 + H (p - p0), fitted by
    least squares to the last `window_s` of (position, M) pairs (NED, metres). Along the track
    H is what the sensors saw change as the vehicle moved; across it the fit has no data and
    gives the least-norm answer, which only matters for predictions across the track."""

    def __init__(self, window_s: float = FIELD_WINDOW_S, min_spread_m: float = FIELD_MIN_SPREAD_M) -> None:
        self.window_s, self.min_spread_m = window_s, min_spread_m
        self._t: list[float] = []
        self._p: list[np.ndarray] = []
        self._m: list[np.ndarray] = []

    def reset(self) -> None:
        self._t, self._p, self._m = [], [], []

    def add(self, t_s: float, pos_ne_m: np.ndarray, m: np.ndarray) -> None:
        if self._t and t_s < self._t[-1]:  # time went backwards (a new flight): start over
            self.reset()
        self._t.append(t_s)
        self._p.append(np.asarray(pos_ne_m, dtype=float))
        self._m.append(np.asarray(m, dtype=float))
        while self._t[0] < t_s - self.window_s:
            del self._t[0], self._p[0], self._m[0]

    def gradient_of_m(self) -> np.ndarray | None:
        """H (2 x 2): dM/dp; None until the fitted positions span min_spread_m."""
        if len(self._t) < 4:
            return None
        p = np.array(self._p)
        centred = p - p.mean(axis=0)
        if np.sqrt((centred ** 2).sum(axis=1).max()) < self.min_spread_m / 2:
            return None
        design = np.c_[centred, np.ones(len(p))]
        sol, *_ = np.linalg.lstsq(design, np.array(self._m), rcond=1e-6)
        return sol[:2].T


def predicted_displacement(vel_ne_mps: np.ndarray, cmd_ne_mps: np.ndarray, horizon_s: float,
                           dead_s: float = RESPONSE_DEAD_S, tau_s: float = RESPONSE_TAU_S) -> np.ndarray:
    """How far the vehicle moves in `horizon_s` (m, NE): at its velocity for the dead time, then
    converging on the command it has been sent with time constant tau_s."""
    v, c = np.asarray(vel_ne_mps, dtype=float), np.asarray(cmd_ne_mps, dtype=float)
    rest = max(horizon_s - dead_s, 0.0)
    return v * min(dead_s, horizon_s) + c * rest + (v - c) * tau_s * (1.0 - np.exp(-rest / tau_s))


class VectorSumController(Controller):
    """Fly along M / |M| at `speed_gain_mps` (capped at `max_speed_mps`), until the stopping rule fires.

    `lead_s` > 0 takes M where the vehicle will be `lead_s` from now instead of where it is: a
    Smith predictor for the autopilot's response lag. Across a plume M is steep and flips at
    the axis; a vehicle that answers its setpoints late (every real autopilot: ArduCopter SITL
    0.3 s dead time, then tau 0.5 s) overshoots the axis on Eq. 1 alone and weaves across it
    (path efficiency 0.53-0.70 on SITL). The prediction: the vehicle's displacement over lead_s
    from its velocity and the last command (predicted_displacement), times the local field's
    dM/dp (LocalField, fitted to the last frames). And the speed falls with the cosine between
    the vehicle's velocity and M (`turn_speed_frac` at the least, 1 = constant speed): turning
    round it slows first; and it covers the field's length scale in no less than
    `scale_time_s` (slower near the source). lead_s = 0, turn_speed_frac = 1 and
    scale_time_s = 0 are Eq. 1 as the paper has it.
    """

    def __init__(self, geometry: SensorGeometry, speed_gain_mps: float = DEFAULT_SPEED_GAIN_MPS, max_speed_mps: float = 3.0,
                 stopping: StoppingRule | None = None, allow_unbalanced: bool = False,
                 min_gradient: float = 1e-9, lead_s: float = DEFAULT_LEAD_S,
                 response_dead_s: float = RESPONSE_DEAD_S, response_tau_s: float = RESPONSE_TAU_S,
                 turn_speed_frac: float = DEFAULT_TURN_SPEED_FRAC, scale_time_s: float = DEFAULT_SCALE_TIME_S) -> None:
        check_geometry(geometry, allow_unbalanced)
        if speed_gain_mps <= 0 or max_speed_mps <= 0:
            raise ValueError(f"speeds must be > 0, got gain {speed_gain_mps}, max {max_speed_mps}")
        self.geometry = geometry
        self.speed_mps = min(speed_gain_mps, max_speed_mps)
        self.stopping = stopping or StoppingRule()
        self.min_gradient = min_gradient
        if not (lead_s >= 0 and response_dead_s >= 0 and response_tau_s > 0):
            raise ValueError(f"lead_s and response_dead_s must be >= 0 s and response_tau_s > 0 s, got "
                             f"{lead_s}, {response_dead_s}, {response_tau_s}")
        if not 0 < turn_speed_frac <= 1:
            raise ValueError(f"turn_speed_frac must be in (0, 1], got {turn_speed_frac}")
        self.lead_s, self.response_dead_s, self.response_tau_s = lead_s, response_dead_s, response_tau_s
        self.turn_speed_frac = turn_speed_frac
        if not scale_time_s >= 0:
            raise ValueError(f"scale_time_s must be >= 0 s, got {scale_time_s}")
        self.scale_time_s = scale_time_s
        centred = geometry.positions_body_m - geometry.positions_body_m.mean(axis=0)
        self._moment_inv = np.linalg.inv(centred.T @ centred)  # the array's C (rotation-invariant norm)
        self.field = LocalField()
        self._done: Command | None = None
        self._last_cmd = np.zeros(2)  # NE m/s: what the vehicle is converging on

    def reset(self) -> None:
        self.stopping.reset()
        self.field.reset()
        self._done = None
        self._last_cmd = np.zeros(2)

    def _ahead(self, frame: SensorFrame, state: VehicleState, m: np.ndarray) -> np.ndarray:
        """M at the vehicle's position lead_s from now (M itself while no field model is fitted)."""
        if self.lead_s == 0:
            return m
        self.field.add(frame.time_s, state.pos_ne_m, m)
        dm_dp = self.field.gradient_of_m()
        if dm_dp is None:
            return m
        move = predicted_displacement(state.vel_ned_mps[:2], self._last_cmd, self.lead_s, self.response_dead_s,
                                      self.response_tau_s)
        change = dm_dp @ move
        # a prediction may turn M round, not make a heading out of nothing: past the source, where
        # M is noise, the field's rise behind would otherwise fly the vehicle on at full speed
        limit = PREDICTION_MAX_GAIN * float(np.linalg.norm(m))
        size = float(np.linalg.norm(change))
        return m + (change * (limit / size) if size > limit else change)

    def _speed(self, heading: np.ndarray, vel_ne_mps: np.ndarray) -> float:
        """speed_mps, times the cosine between where the vehicle goes and where it should
        (at least turn_speed_frac): a vehicle that must turn round slows down first instead of
        overshooting at full speed. Hovering or slow, it starts at full speed."""
        v = np.asarray(vel_ne_mps, dtype=float)
        sv = float(np.hypot(v[0], v[1]))
        if self.turn_speed_frac >= 1.0 or sv < TURN_MIN_SPEED_FRAC * self.speed_mps:
            return self.speed_mps
        return self.speed_mps * max(float(heading @ v) / sv, self.turn_speed_frac)

    def _scale_speed(self, frame: SensorFrame, m: np.ndarray) -> float:
        """The speed at which the vehicle covers the field's length scale L = mean / |gradient|
        in `scale_time_s` (the response lag): near the source, and off the axis of a narrow
        plume, the field changes within a metre and a vehicle at full speed overshoots what it
        has just found. Far out L is tens of metres and this does not bind; 0 turns it off."""
        level = frame.mean_valid()
        if self.scale_time_s <= 0 or not level > 0:
            return self.speed_mps
        gradient = float(np.linalg.norm(self._moment_inv @ m))  # M = C g: back to per metre
        if gradient <= 0:
            return self.speed_mps
        return max(level / gradient / self.scale_time_s, MIN_SCALE_SPEED_FRAC * self.speed_mps)

    def decide(self, frame: SensorFrame, state: VehicleState) -> Command:
        if self._done is not None:  # a finished search stays finished
            return self._done
        valid = frame.valid
        if valid.sum() < MIN_SENSORS:
            return Command.stop(f"{int(valid.sum())} valid sensors, vector-sum needs {MIN_SENSORS}: holding")
        if not np.isfinite(state.yaw_rad):  # the sensor directions are unknown
            return Command.stop("no heading: holding")
        basis = self.geometry.rotate_to_ned(state.yaw_rad)
        if not valid_sensors_span(valid, basis):
            return Command.stop("the valid sensors stand in a line: no direction across it; holding")
        outcome = self.stopping.update(frame.time_s, frame.mean_valid())
        if outcome is not None:
            self._done = Command.stop(f"stopping rule: {outcome}", done=True, outcome=outcome)
            return self._done
        m_here = masked_vector_sum(frame.values, valid, basis)[0]
        m = self._ahead(frame, state, m_here)
        norm = float(np.linalg.norm(m))
        if norm <= self.min_gradient:
            self._last_cmd = np.zeros(2)
            return Command.stop("no gradient across the sensors: holding")
        speed = min(self._speed(m / norm, state.vel_ned_mps[:2]), self._scale_speed(frame, m_here))
        v = speed * m / norm
        self._last_cmd = v
        return Command(vel_ne_mps=(float(v[0]), float(v[1])), reason="following M")

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        """The same law for E x R robots at once (the stopping rule is per vehicle: not applied)."""
        m, count = masked_vector_sum(obs.values, obs.valid, obs.basis_ned_m)
        norm = np.linalg.norm(m, axis=-1)
        hold = (count < MIN_SENSORS) | (norm <= self.min_gradient)
        vel = np.where(hold[..., None], 0.0, self.speed_mps * m / np.where(hold, 1.0, norm)[..., None])
        return BatchCommand(vel, hold)

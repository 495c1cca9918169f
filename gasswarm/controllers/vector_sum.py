"""The paper's vector-sum controller (Sect. 3.1, Eq. 1): M = sum_k s_k v_k."""

from __future__ import annotations

import numpy as np

from gasswarm.controllers.batch_controller import BatchController
from gasswarm.core.batch import BatchCommand, BatchObservation
from gasswarm.core.response import ARDUCOPTER_SITL, ResponseModel, predicted_displacement
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.core.vehicle_state import VehicleState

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


DEFAULT_SPEED_MPS = 1.5  # the cruise speed along M / |M| (the one default: config takes it)
DEFAULT_LEAD_S = 0.8  # s: where the vehicle will be this far ahead is where the heading is taken
FIELD_WINDOW_S = 1.5
FIELD_MIN_SPREAD_M = 0.2  # positions closer together than this give no field model (hovering)
FIELD_MIN_POINTS = 4
PREDICTION_MAX_GAIN = 2.0  # the predicted change of M is at most this many times |M|
DEFAULT_TURN_SPEED_FRAC = 0.3  # turning round, the vehicle slows to this fraction of its speed
TURN_MIN_SPEED_FRAC = 0.3  # below this fraction of its speed the vehicle is taken as not moving
DEFAULT_SCALE_TIME_S = 0.8  # s: the field's length scale is covered in at least this long
MIN_SCALE_SPEED_FRAC = 0.1  # the length scale slows the vehicle to this fraction of its speed at most


class LocalField:
    """M near each robot as a linear function of position, M(p) = M0 + H (p - p0), fitted by
    least squares to its last `window_s` of (position, M) pairs (NE, metres), for E x R robots
    at once. Along the track H is what the sensors saw change as the vehicle moved; across it
    the fit has no data and gives the least-norm answer (a pseudo-inverse), which only matters
    for predictions across the track."""

    def __init__(self, window_s: float = FIELD_WINDOW_S, min_spread_m: float = FIELD_MIN_SPREAD_M) -> None:
        self.window_s, self.min_spread_m = window_s, min_spread_m
        self.reset()

    def reset(self) -> None:
        self._t: list[float] = []
        self._p: list[np.ndarray] = []  # each (E, R, 2)
        self._m: list[np.ndarray] = []
        self._w: list[np.ndarray] = []  # (E, R) bool: that robot's pair was taken at that time

    def add(self, t_s: float, pos_ne_m: np.ndarray, m: np.ndarray, where: np.ndarray) -> None:
        old = len(self._t) - self.kept_with(t_s)
        del self._t[:old], self._p[:old], self._m[:old], self._w[:old]
        self._t.append(t_s)
        self._p.append(np.asarray(pos_ne_m, dtype=float).copy())
        self._m.append(np.asarray(m, dtype=float).copy())
        self._w.append(np.asarray(where, dtype=bool).copy())

    def gradient_of_m(self) -> tuple[np.ndarray, np.ndarray]:
        """(H (E, R, 2, 2): dM/dp, ok (E, R): fitted, its positions spanning min_spread_m)."""
        return fitted_gradient(np.stack(self._w, axis=-1), np.stack(self._p, axis=-2), np.stack(self._m, axis=-2),
                               self.min_spread_m)

    def kept_with(self, t_s: float) -> int:
        """How many of the pairs kept now a pair at t_s keeps (the oldest fall out of the window)."""
        k = 0
        while k < len(self._t) and self._t[k] < t_s - self.window_s:
            k += 1
        return len(self._t) - k

    @staticmethod
    def gradient_with(fields: list["LocalField"], t_s: list[float], pos_ne_m: np.ndarray, m: np.ndarray,
                      where: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """gradient_of_m of R one-robot fields (1 x 1 each) as if each had had `add` called with
        its row of the (1, R) arrays at its own time, as (1, R) arrays; the fields are left as they
        were (the caller adds once the decision stands). The rows' pairs are right-aligned, the
        missing ones not taken: the same fit as each field's own."""
        kept = np.array([f.kept_with(t) for f, t in zip(fields, t_s)], dtype=int)
        depth = int(kept.max()) + 1
        r = len(fields)
        w = np.zeros((1, r, depth), dtype=bool)
        p = np.zeros((1, r, depth, 2))
        mm = np.zeros((1, r, depth, 2))
        if depth > 1:  # every row's kept pairs in one copy each: (row, slot) of each pair, oldest first
            rows = np.repeat(np.arange(r), kept)
            slots = depth - 1 - np.repeat(kept, kept) + (np.arange(len(rows)) - np.repeat(np.cumsum(kept) - kept, kept))
            pick = [(f, int(k)) for f, k in zip(fields, kept) if k]
            w[0, rows, slots] = np.concatenate([x for f, k in pick for x in f._w[-k:]], axis=None)
            p[0, rows, slots] = np.concatenate([x for f, k in pick for x in f._p[-k:]], axis=None).reshape(-1, 2)
            mm[0, rows, slots] = np.concatenate([x for f, k in pick for x in f._m[-k:]], axis=None).reshape(-1, 2)
        w[..., -1], p[..., -1, :], mm[..., -1, :] = where, pos_ne_m, m
        return fitted_gradient(w, p, mm, fields[0].min_spread_m)


def fitted_gradient(w: np.ndarray, p: np.ndarray, m: np.ndarray, min_spread_m: float) -> tuple[np.ndarray, np.ndarray]:
    """LocalField's fit: pairs (positions p (E, R, K, 2), M m (E, R, K, 2)) taken where w (E, R, K)
    -> (H (E, R, 2, 2), ok (E, R))."""
    n = w.sum(axis=-1)
    mean = (p * w[..., None]).sum(axis=-2) / np.maximum(n, 1)[..., None]
    centred = np.where(w[..., None], p - mean[..., None, :], 0.0)
    spread = np.sqrt((centred ** 2).sum(axis=-1).max(axis=-1))
    ok = (n >= FIELD_MIN_POINTS) & (spread >= min_spread_m / 2)
    design = np.concatenate([centred, w[..., None].astype(float)], axis=-1)  # rows not taken: zero
    sol = np.linalg.pinv(design, rcond=1e-6) @ np.where(w[..., None], m, 0.0)  # (E, R, 3, 2)
    return np.swapaxes(sol[..., :2, :], -1, -2), ok


def _reason(obs: BatchObservation, i: int, hold: bool) -> str:
    """Why vehicle i of the (1, R) obs flies or holds (its Command's reason)."""
    if not hold:
        return "following M"
    n = int(obs.valid[0, i].sum())
    if n < MIN_SENSORS:
        return f"{n} valid sensors, vector-sum needs {MIN_SENSORS}: holding"
    if not valid_sensors_span(obs.valid[0, i], obs.basis_ned_m[0, i]):
        return "the valid sensors stand in a line: no direction across it; holding"
    return "no gradient across the sensors: holding"


class VectorSumController(BatchController):
    """Fly along M / |M| at `speed_mps`: Eq. 1 with the live law on top, for one vehicle
    (decide) or E x R robots (decide_batch) by the same code.

    `lead_s` > 0 takes M where the vehicle will be `lead_s` from now instead of where it is: a
    Smith predictor for the autopilot's response lag. Across a plume M is steep and flips at
    the axis; a vehicle that answers its setpoints late (every real autopilot) overshoots the
    axis on Eq. 1 alone and weaves across it (path efficiency 0.53-0.70 on SITL). The
    prediction: the vehicle's displacement over lead_s from its velocity and the last command,
    by the `response` model (core/response.py), times the local field's dM/dp (LocalField,
    fitted to the last frames). And the speed falls with the cosine between the vehicle's
    velocity and M (`turn_speed_frac` at the least, 1 = constant speed): turning round it slows
    first; and it covers the field's length scale in no less than `scale_time_s` (slower near the
    source). lead_s = 0, turn_speed_frac = 1 and scale_time_s = 0 are Eq. 1 as the paper has it.
    """

    def __init__(self, geometry: SensorGeometry, speed_mps: float = DEFAULT_SPEED_MPS, allow_unbalanced: bool = False,
                 min_gradient: float = 1e-9, lead_s: float = DEFAULT_LEAD_S, response: ResponseModel = ARDUCOPTER_SITL,
                 turn_speed_frac: float = DEFAULT_TURN_SPEED_FRAC, scale_time_s: float = DEFAULT_SCALE_TIME_S) -> None:
        super().__init__()
        check_geometry(geometry, allow_unbalanced)
        if not speed_mps > 0:
            raise ValueError(f"speed_mps must be > 0, got {speed_mps}")
        if not (lead_s >= 0 and response.dead_s >= 0 and response.tau_s > 0):
            raise ValueError(f"lead_s and the response's dead time must be >= 0 s and its tau > 0 s, got {lead_s}, "
                             f"{response.dead_s}, {response.tau_s}")
        if not 0 < turn_speed_frac <= 1:
            raise ValueError(f"turn_speed_frac must be in (0, 1], got {turn_speed_frac}")
        if not scale_time_s >= 0:
            raise ValueError(f"scale_time_s must be >= 0 s, got {scale_time_s}")
        self.geometry = geometry
        self._all_span = valid_sensors_span(np.ones(geometry.count, dtype=bool), geometry.positions_body_m)
        self.speed_mps = float(speed_mps)
        self.min_gradient = min_gradient
        self.lead_s, self.response = lead_s, response
        self.turn_speed_frac = turn_speed_frac
        self.scale_time_s = scale_time_s
        self.field = LocalField()
        self.reset()

    def reset(self) -> None:
        super().reset()
        self._forget()

    def _forget(self) -> None:
        """The law's memory (not the tick's time: a batch of a new shape is not a new tick)."""
        self.field.reset()
        self._shape: tuple[int, int] | None = None
        self._t = 0.0
        self._last_cmd: np.ndarray | None = None  # (E, R, 2) NE m/s: what each vehicle converges on
        self._why = ""

    def senses(self, frame: SensorFrame, state: VehicleState) -> bool:
        """At least 3 valid sensors, not in a line, and a heading: what M needs."""
        if not np.isfinite(state.yaw_rad):
            return False
        if frame.valid.all():  # the common case, known since the controller was built
            return self._all_span
        return valid_sensors_span(frame.valid, self.geometry.positions_body_m)

    @property
    def is_eq1(self) -> bool:
        """The paper's law: no lead, no turn or scale speed."""
        return self.lead_s == 0 and self.turn_speed_frac >= 1 and self.scale_time_s <= 0

    def _ahead(self, m: np.ndarray, vel: np.ndarray, last_cmd: np.ndarray, field: tuple) -> np.ndarray:
        """M at each vehicle's position lead_s from now (M itself while no field model is fitted),
        by the field's (dM/dp, fitted)."""
        dm_dp, ok = field
        move = predicted_displacement(vel, last_cmd, self.lead_s, self.response)
        change = np.einsum("...ij,...j->...i", dm_dp, move)
        # a prediction may turn M round, not make a heading out of nothing: past the source, where
        # M is noise, the field's rise behind would otherwise fly the vehicle on at full speed
        limit = PREDICTION_MAX_GAIN * np.linalg.norm(m, axis=-1)
        size = np.linalg.norm(change, axis=-1)
        change = np.where((size > limit)[..., None], change * (limit / np.maximum(size, 1e-300))[..., None], change)
        return np.where(ok[..., None], m + change, m)

    def _turn_speed(self, heading: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """speed_mps, times the cosine between where each vehicle goes and where it should (at
        least turn_speed_frac): a vehicle that must turn round slows down first instead of
        overshooting at full speed. Hovering or slow, it starts at full speed."""
        sv = np.hypot(vel[..., 0], vel[..., 1])
        if self.turn_speed_frac >= 1.0:
            return np.full(sv.shape, self.speed_mps)
        moving = sv >= TURN_MIN_SPEED_FRAC * self.speed_mps
        cos = (heading * vel).sum(axis=-1) / np.maximum(sv, 1e-12)
        return np.where(moving, self.speed_mps * np.maximum(cos, self.turn_speed_frac), self.speed_mps)

    def _scale_speed(self, obs: BatchObservation, m: np.ndarray) -> np.ndarray:
        """The speed at which each vehicle covers the field's length scale L = mean / |gradient|
        in `scale_time_s` (the response lag): near the source, and off the axis of a narrow
        plume, the field changes within a metre and a vehicle at full speed overshoots what it
        has just found. Far out L is tens of metres and this does not bind; 0 turns it off."""
        shape = m.shape[:-1]
        if self.scale_time_s <= 0:
            return np.full(shape, self.speed_mps)
        valid = obs.valid
        level = np.where(valid, obs.values, 0.0).sum(axis=-1) / np.maximum(valid.sum(axis=-1), 1)
        b = obs.basis_ned_m - obs.basis_ned_m.mean(axis=-2, keepdims=True)
        c = np.einsum("...nk,...nl->...kl", b, b)  # M = C g: back to per metre
        det = c[..., 0, 0] * c[..., 1, 1] - c[..., 0, 1] * c[..., 1, 0]
        g = np.stack([c[..., 1, 1] * m[..., 0] - c[..., 0, 1] * m[..., 1],
                      c[..., 0, 0] * m[..., 1] - c[..., 1, 0] * m[..., 0]], axis=-1) / np.where(det > 0, det, 1.0)[..., None]
        gradient = np.linalg.norm(g, axis=-1)
        usable = (level > 0) & (gradient > 0) & (det > 0)
        scale = np.maximum(level / np.maximum(gradient, 1e-300) / self.scale_time_s, MIN_SCALE_SPEED_FRAC * self.speed_mps)
        return np.where(usable, scale, self.speed_mps)

    def decide_batch(self, obs: BatchObservation) -> BatchCommand:
        shape = obs.values.shape[:2]
        self._begin(shape)
        self._t += obs.dt_s

        def field(m_here: np.ndarray, sensing: np.ndarray) -> tuple:
            self.field.add(self._t, obs.pos_ne_m, m_here, sensing)
            return self.field.gradient_of_m()

        cmd, hold, m_here, sensing = self._law(obs, self._last_cmd, field)
        # what each vehicle converges on: kept while it cannot sense, zero when it holds for want of M
        self._last_cmd = np.where(sensing[..., None], cmd, self._last_cmd)
        if shape == (1, 1):
            self._why = _reason(obs, 0, bool(hold[0, 0]))
        return BatchCommand(cmd, hold)

    def _begin(self, shape: tuple[int, int]) -> None:
        if self._shape != shape:
            self._forget()
            self._shape = shape
            self._last_cmd = np.zeros((*shape, 2))

    def _law(self, obs: BatchObservation, last_cmd: np.ndarray, field) -> tuple:
        """The command for every robot of obs from their last ones, changing nothing: (cmd, hold,
        M here, sensing). `field(M here, sensing)` gives the local field's (dM/dp, fitted), asked
        only with a lead."""
        shape = obs.values.shape[:2]
        m_here, count = masked_vector_sum(obs.values, obs.valid, obs.basis_ned_m)
        sensing = count >= MIN_SENSORS
        vel = np.zeros((*shape, 2)) if obs.vel_ne_mps is None else np.asarray(obs.vel_ne_mps, dtype=float)
        m = m_here if self.lead_s == 0 else self._ahead(m_here, vel, last_cmd, field(m_here, sensing))
        norm = np.linalg.norm(m, axis=-1)
        hold = ~sensing | (norm <= self.min_gradient)
        heading = m / np.where(hold, 1.0, norm)[..., None]
        speed = np.minimum(self._turn_speed(heading, vel), self._scale_speed(obs, m_here))
        cmd = np.where(hold[..., None], 0.0, speed[..., None] * heading)
        return cmd, hold, m_here, sensing

    def batch_key(self) -> tuple:
        """Vector-sum controllers alike in every parameter decide their vehicles together."""
        # the sensors' places come with each frame: only their number must agree
        return (type(self), self.geometry.count, self.speed_mps, self.min_gradient, self.lead_s, self.response,
                self.turn_speed_frac, self.scale_time_s, self.field.window_s, self.field.min_spread_m)

    @classmethod
    def decide_rows(cls, controllers: list["VectorSumController"], obs: BatchObservation,
                    dt_s: list[float]) -> BatchCommand:
        """decide_batch of each one-vehicle controller (alike by batch_key) on its row of the
        (1, R) obs, after a tick of dt_s[i], in one call: the same commands, each controller left
        as its own decide_batch leaves it. Nothing is changed until every command is known."""
        first = controllers[0]
        for c in controllers:
            c._begin((1, 1))
        t_s = [c._t + dt for c, dt in zip(controllers, dt_s)]
        last_cmd = np.concatenate([c._last_cmd for c in controllers], axis=1)
        cmd, hold, m_here, sensing = first._law(
            obs, last_cmd, lambda m, s: LocalField.gradient_with([c.field for c in controllers], t_s, obs.pos_ne_m, m, s))
        kept = np.where(sensing[..., None], cmd, last_cmd)
        why = [_reason(obs, i, bool(hold[0, i])) for i in range(len(controllers))]
        for i, c in enumerate(controllers):  # the decisions stand: each controller moves on (appends only)
            c._t = t_s[i]
            if c.lead_s != 0:
                c.field.add(t_s[i], obs.pos_ne_m[:, i:i + 1], m_here[:, i:i + 1], sensing[:, i:i + 1])
            c._last_cmd = kept[:, i:i + 1].copy()
            c._why = why[i]
        return BatchCommand(cmd, hold)

    def describe(self) -> str:
        return self._why

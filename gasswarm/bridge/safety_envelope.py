"""SafetyEnvelope: the layers every velocity command passes before it is sent.

Whatever the controller asks, the setpoint that leaves the bridge respects, in this order:
1. maximum speed (horizontal and vertical) and maximum acceleration (the change from the last
   command over the tick);
2. minimum horizontal separation from every other swarm member, in the air or on the ground
   (from their shared telemetry): the speed closing on a neighbour is limited to
   `min(separation_gain_per_s * g, stop(g)) / 2` at a gap g = d - keep (keep =
   min_separation_m + separation_buffer_m, plus the radius of a neighbour known only as a
   disc), each vehicle taking half: past a peer by sliding, behind one that is landing or
   taking off by waiting; one already too close is pushed apart, at most RETURN_SPEED_MPS
   however many push. Horizontal, because each vehicle's altitude carries its own GPS bias
   (2-5 m is common) while all fly at one height above their homes: a 3-D distance let that
   bias switch the layer off;
3. the geofence (circle or polygon, convex or not, in the shared NE frame): every edge at
   once (core/halfplanes.py), the speed towards each limited to `min(fence_gain_per_s * b,
   b / (T + s / 2a))` at distance b inside its stand-off, flying at speed s: the straight
   stop from s (T of response, then braking at a along the velocity) ends short of every edge.
   Outside, the way back is straight in, towards the nearest point of the fence. The site
   map's walls (line segments) obey the same law at their nearest points, wall_clearance_m
   in place of the fence's edge (the law's stand-off beyond it): an oblique command into a
   wall slides along it (square on it stops; bridge/wall_following.py turns it first);
4. the altitude band, the same way in the vertical;
5. the hard bounds: whatever the layers added, |v_h| <= max_speed_mps and |v_z| <= max_climb_mps.
A command that is not finite (NaN, inf) becomes a stop before any layer ("nonfinite"). The
barrier layers (2-4) come after the comfort ones so that no comfort limit can undo them. Each
returns which layers changed the command; `violations()` checks the state itself (a breach,
not a correction) so the runner can log the first tick of every breach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gasswarm.core.envelope_limits import RETURN_SPEED_MPS, EnvelopeLimits, braking_decel, separation_caps
from gasswarm.core.geofence import EdgeDistances
from gasswarm.core.halfplanes import closest_in_halfplanes

CHANGED_MPS = 0.01  # a layer that moves the command by less than this did not act
MAX_INPUT_MPS = 1e6  # commands beyond this are clipped first (their squares would overflow)
ALT_TOLERANCE_M = 0.5  # the altitude hold overshoots a little; a breach is beyond this


# s: on top of the braking distance, the range covers this long of both vehicles closing at full
# speed before either responds (telemetry age, the autopilot's dead time and its rise)
SEPARATION_REACTION_S = 1.0


def separation_range_for(limits: EnvelopeLimits) -> float:
    """The distance inside which neighbours must be looked at: where the closing-speed limit of
    the separation layer (each vehicle's half) has fallen to max_speed_mps, plus the distance
    both close in SEPARATION_REACTION_S at full speed. Beyond it the limit does not bind, so
    entering the range is no step in the allowed speed (a fixed 15 m range was a step from 5 to
    2.75 m/s: a head-on at 5 m/s came to 2.16 m against a 3 m minimum)."""
    keep = (limits.min_separation_m or 0.0) + limits.separation_buffer_m
    v = limits.max_speed_mps
    # 0.5 * min(k g, stopping_speed(g)) >= v  <=>  g >= max(2 v / k, 2 v T + 2 v^2 / a)
    gap = max(2.0 * v / limits.separation_gain_per_s,
              2.0 * v * limits.response_time_s + 2.0 * v * v / braking_decel(limits))
    return keep + gap + 2.0 * v * SEPARATION_REACTION_S


@dataclass
class EnvelopeResult:
    vel_ned_mps: np.ndarray
    acted: tuple[str, ...]  # layers that changed the command


def _cap_along(v: np.ndarray, n: np.ndarray, cap: float) -> np.ndarray:
    """Remove what exceeds `cap` of v's component along unit vector n."""
    along = float(np.dot(v, n))
    return v - (along - cap) * n if along > cap else v


class SafetyEnvelope:
    """`own_id` (the sysid) breaks the tie between two vehicles at the same horizontal spot:
    the lower id moves south, the higher north, instead of both the same way."""

    def __init__(self, limits: EnvelopeLimits, own_id: int = 0) -> None:
        self.limits = limits
        self.own_id = own_id
        self.separation_range_m = (limits.separation_range_m if limits.separation_range_m is not None
                                   else separation_range_for(limits))
        self._prev: np.ndarray | None = None

    def reset(self, vel_ned_mps: np.ndarray | None = None) -> None:
        """Start again from the vehicle's measured velocity (link back, a new seek): the
        acceleration limit then counts from what the vehicle does, not from nothing."""
        ok = vel_ned_mps is not None and bool(np.all(np.isfinite(vel_ned_mps)))
        self._prev = np.asarray(vel_ned_mps, dtype=float).copy() if ok else None

    def apply(self, vel_ned_mps: np.ndarray, pos_ned_m: np.ndarray, alt_rel_m: float,
              neighbours_ned_m: np.ndarray, dt_s: float, give_way: np.ndarray | None = None,
              neighbour_ids: np.ndarray | None = None, neighbour_radii_m: np.ndarray | None = None) -> EnvelopeResult:
        """`give_way` (bool per neighbour): wait for those (landing, taking off: they will clear
        the space) rather than slide past them as past peers. `neighbour_ids`: their sysids,
        for the tie-break. `neighbour_radii_m`: how far from its position each may be (a peer
        gone silent is a growing disc), kept clear of on top. `dt_s`: vehicle seconds since the
        last command."""
        with np.errstate(over="ignore", invalid="ignore"):  # absurd inputs end as a stop, not as warnings
            return self._apply(vel_ned_mps, pos_ned_m, alt_rel_m, neighbours_ned_m, dt_s, give_way, neighbour_ids,
                               neighbour_radii_m)

    def _apply(self, vel_ned_mps, pos_ned_m, alt_rel_m, neighbours_ned_m, dt_s, give_way, neighbour_ids,
               neighbour_radii_m) -> EnvelopeResult:
        L = self.limits
        v = np.asarray(vel_ned_mps, dtype=float).copy()
        acted = []
        if not np.all(np.isfinite(v)):  # a controller's NaN must not reach the vehicle
            v = np.zeros(3)
            acted.append("nonfinite")
        v = np.clip(v, -MAX_INPUT_MPS, MAX_INPUT_MPS)  # so that no square overflows; the speed layer bounds it

        def step(name: str, new: np.ndarray) -> np.ndarray:
            d = new - v
            if math.sqrt(float(d @ d)) > CHANGED_MPS and name not in acted:
                acted.append(name)
            return new

        v = step("speed", self._speed(v))
        v = step("accel", self._accel(v, dt_s))
        pos = np.asarray(pos_ned_m, dtype=float)
        if not (np.all(np.isfinite(pos)) and math.isfinite(alt_rel_m)):  # where it is not known: stop
            self._prev = np.zeros(3)
            return EnvelopeResult(np.zeros(3), tuple(acted) + ("nonfinite",))
        neighbours_ned_m = np.asarray(neighbours_ned_m, dtype=float).reshape(-1, 3)
        known = np.all(np.isfinite(neighbours_ned_m), axis=1)
        if not known.all():  # a neighbour that cannot be placed is left out, not a NaN in every layer
            neighbours_ned_m = neighbours_ned_m[known]
            give_way = None if give_way is None else np.asarray(give_way)[known]
            neighbour_ids = None if neighbour_ids is None else np.asarray(neighbour_ids)[known]
            neighbour_radii_m = None if neighbour_radii_m is None else np.asarray(neighbour_radii_m)[known]
        if neighbour_radii_m is not None:  # a disc of no size (or NaN) is a point; an infinite one, everywhere
            neighbour_radii_m = np.nan_to_num(np.maximum(neighbour_radii_m, 0.0), nan=0.0, posinf=1e6)
        if L.min_separation_m and len(neighbours_ned_m):
            v = step("separation", self._separation(v, pos, np.asarray(neighbours_ned_m, dtype=float), give_way,
                                                    neighbour_ids, neighbour_radii_m))
        if L.fence is not None or L.walls is not None:
            new, names = self._fence(v, pos[:2])
            d = new - v
            if math.sqrt(float(d @ d)) > CHANGED_MPS:
                acted.extend(n for n in names if n not in acted)
            v = new
        if L.alt_min_m is not None or L.alt_max_m is not None:
            v = step("altitude", self._altitude(v, alt_rel_m))
        v = step("speed", self._speed(v))  # the hard bounds, whatever the barriers added
        if not np.all(np.isfinite(v)):  # a non-finite position or altitude poisoned a layer: stop
            v = np.zeros(3)
            acted.append("nonfinite")
        self._prev = v.copy()
        return EnvelopeResult(v, tuple(acted))

    # ------------------------------------------------------------------ layers
    def _speed(self, v: np.ndarray) -> np.ndarray:
        L = self.limits
        v = v.copy()
        h = float(np.hypot(v[0], v[1]))
        if h > L.max_speed_mps:
            v[:2] *= L.max_speed_mps / h
        v[2] = float(np.clip(v[2], -L.max_climb_mps, L.max_climb_mps))
        return v

    def _accel(self, v: np.ndarray, dt_s: float) -> np.ndarray:
        if self._prev is None or dt_s <= 0:
            return v
        dv = v - self._prev
        max_dv = self.limits.max_accel_mps2 * dt_s
        n = float(np.linalg.norm(dv))
        return self._prev + dv * (max_dv / n) if n > max_dv else v

    def _separation_constraints(self, pos: np.ndarray, others: np.ndarray, give_way: np.ndarray | None = None,
                                ids: np.ndarray | None = None, radii: np.ndarray | None = None
                                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per neighbour in range (arrays, one row each): the horizontal unit vector to it, the
        most this vehicle may close on it horizontally (to keep min_separation_m + the buffer),
        the same against min_separation_m alone (what an urgent push may use of the buffer),
        and whether to wait for it.

        Distance and action are horizontal: the altitude belongs to the altitude hold and band
        (pushing a vehicle down to make room pinned it against alt_min_m under one that then
        landed on it), and altitudes carry GPS bias. Two vehicles at the same horizontal spot
        part along north, the lower sysid south."""
        L = self.limits
        keep = L.min_separation_m + L.separation_buffer_m  # aim outside the limit: telemetry lags
        rel = others[:, :2] - pos[:2]
        d = np.hypot(rel[:, 0], rel[:, 1])
        r = np.zeros(len(d)) if radii is None else np.asarray(radii, dtype=float)
        near = d - r <= self.separation_range_m  # a 50-vehicle swarm: skip the far ones fast
        rel, d, r = rel[near], d[near], r[near]
        flat = d > 1e-3
        normals = np.zeros((len(d), 3))
        if ids is None:
            tie = np.ones(len(d))
        else:
            tie = np.where(np.asarray(ids)[near] > self.own_id, 1.0, -1.0)  # towards the higher id: north
        normals[:, 0] = tie
        normals[flat, 0] = 0.0
        normals[flat, :2] = rel[flat] / d[flat, None]
        wait = np.zeros(len(d), dtype=bool) if give_way is None else np.asarray(give_way, dtype=bool)[near]
        return normals, self._caps(d - r - keep), self._caps(d - r - L.min_separation_m), wait

    def _caps(self, gap: np.ndarray) -> np.ndarray:
        """The closing speed allowed at a gap (this vehicle's half); negative: move apart."""
        return separation_caps(self.limits, gap)

    def _separation(self, v: np.ndarray, pos: np.ndarray, others: np.ndarray,
                    give_way: np.ndarray | None = None, ids: np.ndarray | None = None,
                    radii: np.ndarray | None = None) -> np.ndarray:
        """Past a peer the command slides: the part closing on it too fast is removed, the rest
        kept (two vehicles crossing would otherwise both stop and wait for ever). For a vehicle
        given way to, the command keeps its direction and is scaled down: waiting behind one
        that is landing at the source beats sliding round it and out of the plume. Neighbours
        already too close add a push apart; boxed in by disagreeing constraints, it only moves
        apart. A push from one that cannot move (given way to: landed, landing) or out of a
        breach of min_separation_m goes first, and may use the buffer of a vehicle behind: that
        one then sees it inside its buffer and backs off itself. (Held to the buffer, a vehicle
        queued between a landed one and a peer was pushed by neither and drifted inside
        min_separation_m of the landed one on PX4, whose velocity hold lets it creep.)"""
        normals, caps, hard, wait = self._separation_constraints(pos, others, give_way, ids, radii)
        if not len(caps):
            return v
        along = normals @ v
        slowed = wait & (along > np.maximum(caps, 0.0))
        if slowed.any():
            v = v * float(np.min(np.maximum(caps[slowed], 0.0) / along[slowed]))
        peers = np.flatnonzero(~wait)
        for _ in range(5):  # several peers: project on each constraint, a few passes
            if not np.any(normals[peers] @ v > caps[peers]):
                break  # every constraint holds: a pass would change nothing
            for k in peers:
                v = _cap_along(v, normals[k], caps[k])
        boxed_in = bool(np.any(normals @ v > caps + CHANGED_MPS))
        urgent = (caps < 0) & (wait | (boxed_in & (hard < 0)))
        pushing = urgent if urgent.any() else (caps < 0) & boxed_in
        push = np.zeros(3)
        if pushing.any():
            # one push, not one per neighbour: its direction the sum of theirs, its speed the
            # strongest of theirs (summed, 20 neighbours to give way to pushed at 10 m/s)
            push = caps[pushing] @ normals[pushing]
            most = float(np.max(-caps[pushing]))
            size = float(np.linalg.norm(push))
            if size > most:
                push *= most / size
        if boxed_in:
            v = np.zeros(3)
        # a push apart must not drive it into a third vehicle: scale it to the others' limits,
        # their buffers given up first when the push is urgent
        along = normals @ push
        limits = np.where(urgent.any() & ~pushing, hard, caps)
        limiting = (limits >= 0) & (along > limits)
        scale = float(np.min(limits[limiting] / along[limiting])) if limiting.any() else 1.0
        return v + push * min(scale, 1.0)

    def fence_caps(self, distance_m: np.ndarray, speed_mps: float) -> np.ndarray:
        """The most the vehicle, flying at `speed_mps`, may move towards an edge `distance_m`
        inside the fence (one per edge; negative: it must move away, within the stand-off):
        min(gain b, b / (T + s / 2a)) at b = distance - stand-off. A stop from s takes it
        s T + s^2 / 2a along its path, of which v_n (T + s / 2a) towards the edge. Taken at the
        flying speed, not the speed towards the edge: a vehicle braking along a path that
        grazes an edge closes on it for the whole stop (at a 30-degree corner, the per-edge
        law at the speed towards each edge let ArduCopter out by 2-4 m)."""
        L = self.limits
        room = np.asarray(distance_m, dtype=float) - L.fence_standoff_m
        tau = max(L.response_time_s + speed_mps / (2.0 * braking_decel(L)), 1e-6)  # 0: no braking distance
        stop = room / tau
        return np.where(room >= 0, np.minimum(L.fence_gain_per_s * room, stop),
                        np.maximum(L.fence_gain_per_s * room, -RETURN_SPEED_MPS))

    def _fence(self, v: np.ndarray, pos_ne: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        """Every edge's law at once, the fence's and the walls': the closest command that keeps
        them all, and which of the two bound it ('fence', 'walls': one of its laws active at the
        result; both, when the command changed with none active: a least-bad one). A wall's edge is the nearest point of its segment, the line wall_clearance_m
        off it standing for the fence's edge: an oblique command into a wall slides along it
        (square on, it stops: bridge/wall_following.py turns it first). Outside the fence,
        straight back in towards its nearest point (the nearest edge's normal alone kept the
        speed along the edge: at an acute corner a vehicle spent 99.5 s of 120 outside), within
        the walls' laws and never further out."""
        L = self.limits
        fence, walls = L.fence, (L.walls if L.walls is not None and len(L.walls) else None)
        wanted = v[:2].copy()
        wanted_speed = min(float(np.hypot(*wanted)), L.max_speed_mps)
        parts, kinds = [], []
        back_in = None  # outside the fence: the way in, a constraint of the walls' solve
        if fence is not None:
            inside = fence.inside(pos_ne)
            # most ticks are far from the fence, where no edge's law can bind; with walls, at the top
            # speed (a wall's push, solved at it, must keep the fence's laws too)
            test = wanted_speed if walls is None else L.max_speed_mps
            if not (inside and self.fence_caps(np.array([fence.clearance_m(pos_ne)]), test)[0] >= test):
                edges = fence.edges(pos_ne)
                nearest = int(np.argmin(edges.distance_m))
                if not inside and edges.distance_m[nearest] > 1e-9:  # on an edge counts as inside
                    back_in = edges.towards[nearest]
                    speed = min(max(RETURN_SPEED_MPS, float(wanted @ back_in)), L.max_speed_mps)
                    wanted, wanted_speed = back_in * speed, speed
                else:
                    parts.append(edges)
                    kinds.append("fence")
        if walls is not None:
            w = walls.edges(pos_ne)
            # as the fence's law reads a distance: the line wall_clearance_m off the wall is its edge
            w = EdgeDistances(w.distance_m - L.wall_clearance_m, w.towards, w.nearest_ne_m)
            # every wall whose law could bind at the top speed (the fallback's solve, below)
            if np.any(self.fence_caps(w.distance_m, L.max_speed_mps) < L.max_speed_mps):
                parts.append(w)
                kinds.append("walls")
        if not parts:
            return np.array([*wanted, v[2]]), ("fence",) if back_in is not None else ()
        edges = EdgeDistances(*(np.concatenate([getattr(e, f) for e in parts]) for f in
                                ("distance_m", "towards", "nearest_ne_m")))
        kind = np.concatenate([[k] * len(e.distance_m) for k, e in zip(kinds, parts)])
        extra = None if back_in is None else (-back_in[None], np.zeros(1))  # its speed inwards >= 0
        # the law depends on the speed flown: at the wanted speed; then at the speed that left,
        # whose stops are shorter; without either, at the top speed (out of a stand-off)
        used = wanted_speed
        best, ok = self._within_fence_law(wanted, edges, wanted_speed, extra)
        if ok:
            size = float(np.hypot(*best))
            if size < wanted_speed - CHANGED_MPS:
                again, ok_again = self._within_fence_law(wanted, edges, size, extra)
                if ok_again and np.sum((again - wanted) ** 2) < np.sum((best - wanted) ** 2):
                    best, used = again, size
        else:
            used = L.max_speed_mps
            best, ok = self._within_fence_law(wanted, edges, L.max_speed_mps, extra)
            size = float(np.hypot(*best))
            if not ok and size > L.max_speed_mps:  # no command keeps every edge (a corner too tight
                best = best * (L.max_speed_mps / size)  # for the stand-off): the least bad, bounded
        active = edges.towards @ best >= self.fence_caps(edges.distance_m, used) - CHANGED_MPS
        names = ("fence",) if back_in is not None else ()
        names += tuple(k for k in ("fence", "walls") if k not in names and np.any(active & (kind == k)))
        if not names:  # changed with no law active at the result (a bounded least-bad one): both may have
            names = tuple(dict.fromkeys(kinds))
        return np.array([best[0], best[1], v[2]]), names

    def _within_fence_law(self, wanted: np.ndarray, edges, speed: float,
                          extra: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, bool]:
        """The command nearest `wanted` that keeps every edge's law taken at `speed`, and no
        faster than that; `extra`: (normals, bounds) kept as well, n . v <= b."""
        caps = self.fence_caps(edges.distance_m, speed)
        binding = caps < speed + CHANGED_MPS  # an edge whose law allows the whole speed cannot bind
        normals, bounds = edges.towards[binding], caps[binding]
        if extra is not None:
            normals, bounds = np.concatenate([normals, extra[0]]), np.concatenate([bounds, extra[1]])
        if np.all(bounds >= 0):  # scaled down, the command keeps every such law: no need to bound it first
            h, ok = closest_in_halfplanes(wanted, normals, bounds)
            size = float(np.hypot(*h))
            return (h * (speed / size) if size > speed else h), ok
        # a push out of a stand-off: no faster than `speed` is a constraint of the solve, since
        # scaling a push down would break the law that asks for it
        return closest_in_halfplanes(wanted, normals, bounds, max_norm=speed)

    def _altitude(self, v: np.ndarray, alt_m: float) -> np.ndarray:
        L = self.limits
        climb = -v[2]
        if L.alt_max_m is not None:
            room = L.alt_max_m - alt_m
            climb = min(climb, L.alt_gain_per_s * room if room >= 0 else -RETURN_SPEED_MPS)
        if L.alt_min_m is not None:
            room = alt_m - L.alt_min_m
            climb = max(climb, -L.alt_gain_per_s * room if room >= 0 else RETURN_SPEED_MPS)
        return np.array([v[0], v[1], -climb])

    # ------------------------------------------------------------------ breaches
    def violations(self, pos_ned_m: np.ndarray, alt_rel_m: float,
                   neighbours_ned_m: np.ndarray) -> list[tuple[str, str]]:
        """(kind, description) of every limit the state itself breaks now."""
        L = self.limits
        out = []
        if L.fence is not None and not L.fence.inside(np.asarray(pos_ned_m)[:2]):
            out.append(("geofence", f"outside the geofence at NE {np.round(pos_ned_m[:2], 2).tolist()} m"))
        if L.walls is not None and len(L.walls):
            d = L.walls.clearance_m(np.asarray(pos_ned_m)[:2])
            if d < L.wall_clearance_m:
                out.append(("wall", f"{d:.2f} m from a wall, inside wall_clearance_m {L.wall_clearance_m:g}"))
        if L.alt_max_m is not None and alt_rel_m > L.alt_max_m + ALT_TOLERANCE_M:
            out.append(("altitude", f"altitude {alt_rel_m:.2f} m above alt_max_m {L.alt_max_m:g}"))
        if L.alt_min_m is not None and alt_rel_m < L.alt_min_m - ALT_TOLERANCE_M:
            out.append(("altitude", f"altitude {alt_rel_m:.2f} m below alt_min_m {L.alt_min_m:g}"))
        if L.min_separation_m and len(neighbours_ned_m):
            rel = np.asarray(neighbours_ned_m)[:, :2] - np.asarray(pos_ned_m)[:2]
            d = float(np.min(np.hypot(rel[:, 0], rel[:, 1])))
            if d < L.min_separation_m:
                out.append(("separation", f"{d:.2f} m (horizontal) from the nearest vehicle, min_separation_m "
                                          f"{L.min_separation_m:g}"))
        return out

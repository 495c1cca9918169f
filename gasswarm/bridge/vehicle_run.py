"""VehicleRun: one vehicle's flight as the runner keeps it (its parts, phase, outcome, track and
counters), and what the summary and the flight log report of it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gasswarm.bridge.link.vehicle_link import VehicleLink
from gasswarm.bridge.mission import Phase
from gasswarm.bridge.safety_envelope import SafetyEnvelope
from gasswarm.batchsim.turbulent_world import ROBOT_RADIUS_M
from gasswarm.sensors.sensor_array import SensorArray
from gasswarm.controllers.base import Controller
from gasswarm.core.path_metrics import arrival_efficiency, first_arrival
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.fields.walls import shortest_path_m



@dataclass
class VehicleRun:
    """One vehicle's flight: its parts and what the live view and summary report."""

    name: str
    link: VehicleLink
    array: SensorArray
    controller: Controller
    phase: Phase = Phase.WAITING
    outcome: str = ""  # how its seek ended (mission.py's names, a controller's, "aborted", "timeout")
    error: str = ""
    last_state: VehicleState | None = None
    last_level: float | None = None
    last_reason: str = ""
    path_length_m: float = 0.0
    seek_time_s: float = 0.0
    envelope: SafetyEnvelope | None = None
    holding: bool = False
    abandoned: bool = False  # the seek was given up (control loop stalled): it must not command
    link_lost_since_s: float | None = None
    link_losses: int = 0
    link_lost_s: float = 0.0
    streams_requested_s: float = -math.inf
    outage_end_s: float | None = None  # when the last outage the bridge recorded ended
    stream_gaps_seen: int = 0
    no_heading: bool = False  # holding for want of a fresh ATTITUDE
    separation_acted_s: float = -math.inf  # when the separation layer last changed its command
    nearest_m: float | None = None  # horizontal distance to the nearest other vehicle, last tick
    launch_ne_m: np.ndarray | None = None  # where it took off: home for on_source rtl
    returned: str | None = None  # on_source rtl: how the flight home ended
    handed_over: str | None = None  # the mode it was handed over in (a pilot's, a failsafe's), if it was
    closest_m: float = math.inf  # the least nearest_m while the bridge flew it (seek, way home)
    best_level: float = -math.inf  # the highest mean reading of the seek, and where it was taken
    best_ne_m: np.ndarray | None = None
    violations: dict = field(default_factory=dict)  # breach -> ticks in breach
    breaching: set = field(default_factory=set)
    interventions: dict = field(default_factory=dict)  # envelope layer -> ticks it changed the command
    # the way it follows a wall along ([wall index, direction], NaN: none; bridge/wall_following.py)
    wall_held: np.ndarray = field(default_factory=lambda: np.full((1, 1, 2), np.nan))
    track: list = field(default_factory=list)  # its position (NE m) every tick it was flown, the seek first
    track_t_s: list = field(default_factory=list)  # when (the run's seconds), point by point
    seek_points: int = 0  # how many of the track's points are its seek's
    shared_s: float = -math.inf  # when it last shared its reading (vehicle s)
    heard_s: dict = field(default_factory=dict)  # peer sysid -> when its last reading handed over was heard
    readings_shared: int = 0
    readings_heard: dict = field(default_factory=dict)  # peer sysid -> readings handed to the controller
    held_off_by: str | None = None  # held_off: the vehicle ahead that held the spot
    queued_since_s: float | None = None  # at its stand-off behind a vehicle ahead since (guidance.py)
    # its seek ended at the source: it found it, or queued behind one that is at the source (a
    # held_off judged by readings alone, out of the plume, is not); what it announces per drone
    at_source: bool = False

    def arrival(self, source_ne_m: np.ndarray, walls_m: np.ndarray | None = None) -> dict | None:
        """Its seek scored as the simulator scores a run (SniffySquad's): when it first came within
        ARRIVAL_RADIUS_M of the simulated plume's true source (seconds since the first tick of its
        seek that it flew, and the run's seconds), the path it flew until then, and (shortest way
        there - the radius) / that path, the shortest way from where that tick found it, round the
        plume's walls (K, 4) if it has any, kept the simulator's robot radius off their ends; None
        if it never came that close. What it declared is its outcome: a vehicle may declare the
        source before it comes this close, or after."""
        n = min(self.seek_points, len(self.track), len(self.track_t_s))
        seek = np.asarray(self.track[:n], dtype=float).reshape(-1, 2)
        times = np.asarray(self.track_t_s[:n], dtype=float)
        known = np.isfinite(seek).all(axis=1)  # a position that is not finite is no position
        seek, times = seek[known], times[known]
        found = first_arrival(seek, source_ne_m)
        if found is None:
            return None
        k, path_m = found
        source = np.asarray(source_ne_m, dtype=float)[:2]
        walls = np.zeros((1, 0, 4)) if walls_m is None else np.asarray(walls_m, dtype=float).reshape(1, -1, 4)
        # no room's edge: live, only the geofence bounds the way
        shortest = shortest_path_m(seek[None, :1], source[None], walls, ROBOT_RADIUS_M,
                                   (-np.inf, np.inf, -np.inf, np.inf))
        eff = float(arrival_efficiency(shortest[0, 0], path_m))
        return {"time_s": round(float(times[k] - times[0]), 2), "run_time_s": round(float(times[k]), 2),
                "path_m": round(path_m, 3), "path_efficiency": None if np.isnan(eff) else round(eff, 3)}

    def summary(self, source_ne_m: np.ndarray, walls_m: np.ndarray | None = None) -> dict:
        s = self.last_state
        dist = None if s is None else float(np.linalg.norm(s.pos_ne_m - source_ne_m))
        # the simulated plume's true source: how close the seek came (SniffySquad's success is
        # coming within 0.5 m), whether or not the vehicle then knew it was there; the landing
        # after it is not in the track (final_distance_m is after it)
        closest = min((float(np.linalg.norm(np.asarray(p)[:2] - source_ne_m[:2])) for p in self.track), default=None)
        return {"vehicle": self.name, "outcome": self.outcome or ("error" if self.error else "unfinished"),
                "final_distance_m": None if dist is None else round(dist, 3),
                "closest_to_source_m": None if closest is None else round(closest, 3),
                "path_length_m": round(self.path_length_m, 3), "time_s": round(self.seek_time_s, 2),
                "final_position_ne_m": None if s is None else [round(float(x), 3) for x in s.pos_ne_m],
                "final_sensor_mean": None if self.last_level is None else round(self.last_level, 4),
                "landed": s is not None and s.landed,
                "source_estimate": None if self.best_ne_m is None else {
                    "position_ne_m": [round(float(x), 3) for x in self.best_ne_m],
                    "reading": round(self.best_level, 4)},
                "sensor_counters": getattr(self.array, "counters", None),
                "link_losses": self.link_losses, "link_lost_s": round(self.link_lost_s, 2),
                "safety_violations": dict(self.violations), "safety_interventions": dict(self.interventions),
                "closest_approach_m": round(self.closest_m, 3) if math.isfinite(self.closest_m) else None,
                "arrival": self.arrival(source_ne_m, walls_m),
                "returned": self.returned, "held_off_by": self.held_off_by, "handed_over": self.handed_over,
                "readings_shared": self.readings_shared, "readings_heard": {str(k): n for k, n in self.readings_heard.items()},
                "link_counters": self.link.counters.public(),
                "error": self.error or None}

    def log_row(self, t_s: float, state: VehicleState, frame, vel, cmd, limits) -> dict:
        """One tick of its seek as a flight-log row (t_s: seconds since the run began)."""
        return {"t_s": round(t_s, 3), "vehicle": self.name, "boot_s": state.boot_time_s,
                "pos_n_m": round(float(state.pos_ned_m[0]), 3), "pos_e_m": round(float(state.pos_ned_m[1]), 3),
                "pos_d_m": round(float(state.pos_ned_m[2]), 3), "alt_rel_m": round(state.alt_rel_m, 3),
                "vel_n_mps": float(state.vel_ned_mps[0]), "vel_e_mps": float(state.vel_ned_mps[1]),
                "vel_d_mps": float(state.vel_ned_mps[2]), "yaw_rad": round(state.yaw_rad, 4), "mode": state.mode,
                "armed": state.armed, "values": [round(float(v), 5) for v in frame.values],
                "valid": [bool(v) for v in frame.valid], "cmd_vn_mps": round(float(vel[0]), 4),
                "cmd_ve_mps": round(float(vel[1]), 4), "cmd_vd_mps": round(float(vel[2]), 4),
                "hold": cmd.hold, "reason": cmd.reason, "limits": list(limits),
                "nearest_m": None if self.nearest_m is None else round(self.nearest_m, 3)}


def level(r: VehicleRun) -> float:
    """The vehicle's last mean reading; -inf before its first (a reading of 0 is a reading)."""
    return -math.inf if r.last_level is None else r.last_level

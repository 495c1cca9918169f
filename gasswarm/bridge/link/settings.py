"""The link's settings (timings in vehicle seconds) and its counters."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Mapping


from gasswarm.mavlink.dialect import M

GCS_COMPONENT = M.MAV_COMP_ID_MISSIONPLANNER
USER_COMPONENTS = range(M.MAV_COMP_ID_USER1, M.MAV_COMP_ID_USER75 + 1)


def per_drone_component(sysid: int) -> int:
    """The component id of the bridge that flies vehicle `sysid` alone (one bridge per drone):
    its own, from MAVLink's user range, so that a router that joins every bridge and drone
    sends each COMMAND_ACK to the bridge it answers. Ten bridges all (255, 190) behind
    mavlink-router: it routed each drone's answers to one of them, and the rest timed out
    (ArduPilot's GCS failsafe counts sysid 255's heartbeats only: the sysid stays)."""
    return USER_COMPONENTS[(sysid - 1) % len(USER_COMPONENTS)]


@dataclass(frozen=True)
class PeerPolicy:
    """The swarm's other vehicles that this link may hear (one bridge per drone: through the
    router that joins the drones' links). Any other sysid is ignored, and counted."""

    sysids: frozenset[int] = frozenset()
    # their MAVLink 2 keys: with signing on this link, a peer's frames must carry its own signature
    keys: Mapping[int, bytes] = field(default_factory=dict)
    # how fast a peer may still be moving once its reports stop: the swarm's max_speed_mps (its
    # own bridge flies it within the same envelope)
    speed_bound_mps: float = 5.0


@dataclass
class LinkSettings:
    """Timings in vehicle seconds, rates in Hz of vehicle time."""

    heartbeat_timeout_s: float = 15.0
    ack_timeout_s: float = 1.5
    # a command without an ACK, or answered TEMPORARILY_REJECTED, is sent again, this many times
    # in all: on a lossy radio (20 % each way) one attempt in three gets no ACK
    ack_attempts: int = 8
    position_timeout_s: float = 90.0  # ArduPilot sends no position until its EKF has one (~40 s)
    arm_attempts: int = 30
    arm_retry_s: float = 2.0
    takeoff_timeout_s: float = 60.0
    land_timeout_s: float = 60.0
    setpoint_rate_hz: float = 10.0
    telemetry_rate_hz: float = 10.0
    command_max_age_s: float = 0.5
    offboard_warmup_s: float = 1.5  # PX4 wants > 2 Hz setpoints for 1 s before OFFBOARD
    gcs_sysid: int = 255
    gcs_compid: int = GCS_COMPONENT  # per_drone_component(sysid) for one bridge per drone
    signing_key: bytes | None = None  # 32 bytes: sign everything, accept only signed telemetry
    timesync_period_s: float = 1.0  # TIMESYNC round trips measure the link's latency
    # the autopilot's velocity estimate off its own position track (PX4 SIH: 0.29 m/s rms,
    # wandering over seconds) is measured and taken out of every setpoint, low-passed over this
    # long (1 s was the best of 1-5 s offline); None: not corrected (the default: on a real GPS
    # a position glitch would become a setpoint error)
    velocity_bias_tau_s: float | None = None
    # TCP: connection attempts per round and the wall seconds between them (pymavlink's); after a
    # failed round the link waits RECONNECT_PAUSE_S and tries again until it is closed
    connect_tries: int = 10
    connect_retry_wall_s: float = 0.5
    peers: PeerPolicy = field(default_factory=PeerPolicy)
    # the hard bounds of the setpoint as it leaves (after the velocity-bias correction): the
    # envelope's max_speed_mps and max_climb_mps; None: not bounded here
    max_speed_mps: float | None = None
    max_climb_mps: float | None = None


@dataclass
class LinkCounters:
    messages: int = 0
    foreign: int = 0  # from another sysid/compid than the configured vehicle
    setpoints_sent: int = 0
    stale_commands: int = 0  # setpoints sent as zero because the controller was silent
    unsigned_rejected: int = 0
    bad_signature: int = 0
    reboots: int = 0  # the autopilot's boot time went backwards
    command_retries: int = 0
    acks_inferred: int = 0  # commands taken as done by what the vehicle did, their ACKs lost
    bad_position: int = 0  # GLOBAL_POSITION_INT without a fix or off the globe, dropped
    bad_attitude: int = 0  # ATTITUDE with a yaw that is not a finite number, dropped
    stream_gaps: int = 0  # setpoint stream silent longer than the autopilot's setpoint timeout
    velocity_bias_max_mps: float = 0.0  # the largest velocity-estimate bias taken out of the setpoints
    replayed: int = 0  # signed, but with a timestamp already seen (a recording played back)
    foreign_address: int = 0  # UDP datagrams from another address than the vehicle's (udpin links)
    implausible_position: int = 0  # its own or a peer's position refused: faster than a multicopter, or a jump
    unknown_peer: int = 0  # telemetry from a vehicle the scenario does not name
    readings_refused: int = 0  # shared readings (and seek states) refused: not a number, too often, or from no known peer
    peers_dropped: int = 0  # peers silent past their autopilot's horizon, taken out of the picture
    statustexts: deque = field(default_factory=lambda: deque(maxlen=50))
    # wall seconds from a decision's sensor read (command_velocity's input_wall_s) to its setpoint
    # leaving the socket; commands without inputs (the zero of a hold or a stop) are not counted
    command_to_setpoint_s: deque = field(default_factory=lambda: deque(maxlen=100_000))

    def public(self) -> dict:
        return {k: getattr(self, k) for k in ("messages", "foreign", "setpoints_sent", "stale_commands",
                                               "unsigned_rejected", "bad_signature", "reboots", "command_retries",
                                               "acks_inferred",
                                               "bad_position", "bad_attitude", "stream_gaps",
                                               "velocity_bias_max_mps", "replayed", "foreign_address",
                                               "implausible_position", "unknown_peer", "readings_refused",
                                               "peers_dropped")}

"""TelemetryDecoder: what the autopilot reports, decoded and kept: heartbeat (flavour, mode, armed), position in
the swarm's shared frame, attitude, boot time (reboots), ACKs, TIMESYNC latency, STATUSTEXT.
Only the configured sysid/compid counts, and the peers the scenario names (link/peers.py); the
rest is counted and named once in the log. With signing, each sender's frames must carry its
own key's signature; a position no multicopter could have flown to is refused, its own too.

A part of MavlinkVehicle (bridge/link/mavlink_vehicle.py), whose __init__ holds the state
every part shares."""

from __future__ import annotations

import math
from collections import deque
import statistics

import numpy as np

from gasswarm.bridge.link.peers import PeerView
from gasswarm.mavlink.dialect import M
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.mavlink.flavours import ARDUPILOT, flavour_for_autopilot
from gasswarm.mavlink.shared_reading import (COMPANION_COMPID, GAS_NAME, SEEK_NAME, SEEK_PERIOD_S, SEEK_STATES, decode,
                                             is_gas_reading, is_seek_state)
from gasswarm.mavlink.signing import BAD_SIGNATURE, NO_KEY, REPLAYED, UNSIGNED

HOME_MEDIAN_OF = 31  # position reports the home altitude is the median of
STREAM_ARRIVALS_KEPT = 4  # arrivals of each message kept: its rate, seen (flight_procedures.py)
GROUND_ALT_MEDIAN_OF = 5  # altitude reports on the ground that home at arming is the median of
REFUSAL_LOG_S = 60.0  # a sender's refused frames are named in the log once per this long, per reason
STATUSTEXT_REPEAT_S = 10.0  # vehicle s: the same STATUSTEXT is logged once per this long, its repeats counted


# EXTENDED_SYS_STATE's landed_state, as on the ground or not (UNDEFINED is absent: not said)
ON_GROUND = {M.MAV_LANDED_STATE_ON_GROUND: True, M.MAV_LANDED_STATE_IN_AIR: False,
             M.MAV_LANDED_STATE_TAKEOFF: False, M.MAV_LANDED_STATE_LANDING: False}


def has_fix(msg) -> bool:
    """A GLOBAL_POSITION_INT that is a place on Earth (0, 0 is what an autopilot without a fix sends)."""
    return not (msg.lat == 0 and msg.lon == 0) and abs(msg.lat) <= 900_000_000 and abs(msg.lon) <= 1_800_000_000


class TelemetryDecoder:
    @property
    def seconds_since_heartbeat(self) -> float:
        return self.clock.now() - self._last_heartbeat_s

    @property
    def seconds_since_position(self) -> float:
        return self.clock.now() - self._pos_time_s

    @property
    def latency_s(self) -> float:
        """One-way link latency (vehicle seconds): half the median TIMESYNC round trip, 0 until
        measured. Telemetry is this old when it arrives; a setpoint takes this long to act."""
        return self._latency_s

    def _on_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        own = src[0] == self.sysid
        if not own and src[0] not in self.peer_table.sysids:
            self.counters.foreign += 1  # another bridge's heartbeat (its GCS sysid), a stranger
            if src[0] != self.settings.gcs_sysid:
                if kind == "HEARTBEAT" and msg.type != M.MAV_TYPE_GCS:
                    self.counters.unknown_peer += 1  # a vehicle the scenario does not name
                self._name_foreign(src, kind, "nor a peer the scenario names")
            return
        if self._signatures is not None and src[0] in self._keys:
            why = self._signatures.check(msg)
            if why is not None:
                self._refused(src[0], why)
                return
        if self._tlog is not None:  # all it heard of its vehicle and its peers, as a GCS's log would
            self._tlog.write(msg.get_msgbuf())
        if own and self._forward is not None:  # its vehicle's, every component: to the GCS
            self._forward(msg)
        if src != (self.sysid, self.compid):
            self.counters.foreign += 1
            if not own:
                self._peer_message(src[0], kind, msg)
            else:
                self._name_foreign(src, kind, "")
            return
        self.counters.messages += 1
        now = self.clock.now()
        msg_id = msg.get_msgId()
        times = self._arrival_times_s.get(msg_id)
        if times is None:
            times = self._arrival_times_s[msg_id] = deque(maxlen=STREAM_ARRIVALS_KEPT)
        times.append(now)
        if kind == "HEARTBEAT":
            if msg.type == M.MAV_TYPE_GCS:
                return
            flavour = flavour_for_autopilot(msg.autopilot)
            armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed != self._armed:
                self._home_at_arming(armed)
            with self._lock:
                self.flavour = self.flavour or flavour
                self._armed = armed
                self._mode = (self.flavour or ARDUPILOT).mode_name(msg.custom_mode)
                self._last_heartbeat_s = now
                self._heartbeats += 1
            self._vehicle_heard = True
            self._heartbeat_seen.set()
        elif kind == "GLOBAL_POSITION_INT":
            if not has_fix(msg):
                self.counters.bad_position += 1  # no fix (0, 0) or not a place on Earth
                return
            if 0 < self._pos_boot_ms - msg.time_boot_ms < 1000:
                return  # overtaken by a newer one (a reordering link): keep the newer
            self._pos_boot_ms = msg.time_boot_ms
            alt_amsl = msg.alt / 1000.0
            pos = self.frame.to_ned(msg.lat / 1e7, msg.lon / 1e7, alt_amsl)
            if self._home_fixed_amsl_m is None:
                # on the ground: home from alt less a median of (alt - relative_alt), since PX4
                # SIH's relative_alt jumps by up to 1.5 m in one report in seven (in flight more
                # often, and a median of it ran 0.2-0.5 m high) while alt stays smooth
                self._home_samples.append(alt_amsl - msg.relative_alt / 1000.0)
                self._ground_alts.append(alt_amsl)
                home = statistics.median(self._home_samples)  # np.median: 8x the time, 10 Hz a vehicle
            else:
                home = self._home_fixed_amsl_m
            vel = np.array([msg.vx, msg.vy, msg.vz], dtype=float) / 100.0
            if not self._own_track.accept(pos, vel, now):  # faster than it flies, or a jump: not its own
                self.counters.implausible_position += 1
                return
            if self.settings.velocity_bias_tau_s is not None:
                self._bias.update(msg.time_boot_ms / 1000.0, pos, vel)
                self.counters.velocity_bias_max_mps = round(max(self.counters.velocity_bias_max_mps,
                                                                float(np.hypot(*self._bias.bias_ne_mps))), 3)
            with self._lock:
                self._pos_ned = pos
                self._vel_ned = vel
                self._alt_rel_m = alt_amsl - home
                self._home_amsl_m = home
                self._boot_time(msg.time_boot_ms / 1000.0)
                self._pos_time_s = now
            self._position_seen.set()
        elif kind == "ATTITUDE":
            if not (math.isfinite(msg.yaw) and math.isfinite(msg.yawspeed)):
                self.counters.bad_attitude += 1  # a NaN heading would turn every sensor direction
                return
            with self._lock:
                self._yaw_rad = float(msg.yaw)
                self._yaw_rate_radps = float(msg.yawspeed)
                self._yaw_time_s = now
        elif kind == "EXTENDED_SYS_STATE":
            with self._lock:
                self._on_ground = ON_GROUND.get(msg.landed_state)  # UNDEFINED: not said
        elif kind == "SYSTEM_TIME":
            with self._lock:
                self._boot_time(msg.time_boot_ms / 1000.0)
        elif kind == "COMMAND_ACK":
            # an answer to another station on the same network (a GCS, a bridge behind the same
            # router) is not ours; 0 (unset, MAVLink 1 senders) is anyone's
            if getattr(msg, "target_system", 0) not in (0, self.settings.gcs_sysid) or \
                    getattr(msg, "target_component", 0) not in (0, self.settings.gcs_compid):
                return
            with self._ack_cond:
                gen = self._acks.get(msg.command, (0, 0))[0] + 1
                self._acks[msg.command] = (gen, msg.result)
                self._ack_cond.notify_all()
        elif kind == "TIMESYNC":
            if msg.tc1 != 0 and 0 < msg.ts1:  # the answer to ours: ts1 is our send time (ns)
                rtt = now - msg.ts1 / 1e9
                if 0 <= rtt < 10.0:
                    self._rtts_s.append(rtt)
                    self._latency_s = statistics.median(self._rtts_s) / 2.0  # read every tick: keep it
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.counters.statustexts.append((now, msg.severity, text))
            self._log_statustext(text, now, msg.severity)

    def _log_statustext(self, text: str, now: float, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """Each text once per STATUSTEXT_REPEAT_S, the repeats counted: a PX4 on a router that
        relays the others' ODOMETRY said "estimator_type 8 unsupported" hundreds of times a
        second, and the log of every one of them blocked the bridge's loops on its full stderr.
        CRITICAL and worse (a failsafe) are logged every time."""
        last = self._statustext_logged.get(text)
        if last is not None and now - last[0] < STATUSTEXT_REPEAT_S and severity > M.MAV_SEVERITY_CRITICAL:
            self._statustext_logged[text] = (last[0], last[1] + 1)
            return
        repeats = f" (and {last[1]} times more in the {STATUSTEXT_REPEAT_S:g} s before)" if last and last[1] else ""
        if len(self._statustext_logged) >= 256:  # bounded: a vehicle may put a counter in its text
            self._statustext_logged.clear()
        self._statustext_logged[text] = (now, 0)
        self.log(f"{self.name}: autopilot says: {text}{repeats}")

    def _name_foreign(self, src: tuple[int, int], kind: str, also: str) -> None:
        """Once per sender (at most 64 named): what this link ignores."""
        if src not in self._foreign_seen and len(self._foreign_seen) < 64:
            self._foreign_seen.add(src)
            self.log(f"{self.name}: ignoring {kind} and everything else from sysid {src[0]} compid {src[1]} "
                     f"(this link expects sysid {self.sysid} compid {self.compid}{', ' + also if also else ''})")

    def _refused(self, sysid: int, why: str) -> None:
        """A frame whose signature did not hold: counted, and named in the log once per sender
        and reason per REFUSAL_LOG_S (a swarm whose bridges do not share each other's keys
        used to fly without separation, and without a word)."""
        c = self.counters
        if why == UNSIGNED:
            c.unsigned_rejected += 1
        elif why in (BAD_SIGNATURE, NO_KEY):
            c.bad_signature += 1
        elif why == REPLAYED:
            c.replayed += 1
        now = self.clock.now()
        key = (sysid, why)
        if now - self._refusals_logged.get(key, -math.inf) >= REFUSAL_LOG_S and len(self._refusals_logged) < 256:
            self._refusals_logged[key] = now
            whose = "its vehicle" if sysid == self.sysid else f"peer sysid {sysid}"
            hint = {UNSIGNED: "it is not signed", BAD_SIGNATURE: "it is signed with another key than the config gives it",
                    NO_KEY: "the config gives no key for it", REPLAYED: "its timestamp is old (played back?)"}[why]
            self.log(f"{self.name}: refusing frames from {whose}: {hint}")

    def _peer_message(self, sysid: int, kind: str, msg) -> None:
        """A peer's telemetry heard on this link (one bridge per drone, the drones' links joined
        by a router): its position and whether a bridge flies it, for the separation layer, and
        its shared reading. GCSs and anything that is not ArduPilot or PX4 are left out."""
        table = self.peer_table
        if kind == "HEARTBEAT":
            flavour = flavour_for_autopilot(msg.autopilot)
            if msg.type != M.MAV_TYPE_GCS and flavour is not None:
                armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                with self._lock:
                    table.heartbeat(sysid, flavour, armed, flavour.mode_name(msg.custom_mode))
        elif kind == "NAMED_VALUE_FLOAT" and is_gas_reading(msg):
            with self._lock:
                table.reading(sysid, float(msg.value))
        elif kind == "NAMED_VALUE_INT" and is_seek_state(msg):
            with self._lock:  # from the peer's companion computer only, as its bridge sends it
                table.seek_state(sysid, int(msg.value), msg.get_srcComponent() == COMPANION_COMPID)
        elif kind == "GLOBAL_POSITION_INT" and has_fix(msg):
            pos = self.frame.to_ned(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0)
            vel = np.array([msg.vx, msg.vy, msg.vz], dtype=float) / 100.0
            with self._lock:
                table.position(sysid, pos, vel, msg.relative_alt / 1000.0)

    def peers(self) -> dict[int, PeerView]:
        with self._lock:
            return self.peer_table.peers()

    def peer_readings(self) -> dict[int, tuple[float, float]]:
        """The other vehicles' fresh shared gas readings: sysid -> (level, when heard, vehicle s)."""
        with self._lock:
            return self.peer_table.readings()

    def share_reading(self, level: float) -> bytes:
        """Send this vehicle's level to the others (NAMED_VALUE_FLOAT "GAS" from its companion
        computer, signed like the link); returns the frame, for a one-process bridge to hand to
        its other vehicles."""
        msg = M.MAVLink_named_value_float_message(int(self.clock.now() * 1000) & 0xFFFFFFFF, GAS_NAME.encode(),
                                                  float(level))
        return self.send_as(msg, self.sysid, COMPANION_COMPID)

    def announce_seek(self, outcome: str) -> None:
        """Tell the others (one bridge per drone: through the router) that this vehicle's seek
        ended at the source, as `outcome` (held_off, source_found): NAMED_VALUE_INT "SEEK" from
        its companion computer now and every SEEK_PERIOD_S until the link closes. Any other
        outcome ends the announcement (flying home: no longer at the source); the others forget
        it after SEEK_FORGET_PERIODS unheard."""
        value = SEEK_STATES.get(outcome)
        if value is None:
            self._seek_state = None
        elif self._io is not None:
            self._seek_state = value
            self._next_seek_s = self.clock.now()
            self._io.call_soon(self._wake)

    def _send_seek_state(self, now: float) -> None:
        """On the I/O loop, from the stream's tick."""
        msg = M.MAVLink_named_value_int_message(int(now * 1000) & 0xFFFFFFFF, SEEK_NAME.encode(), self._seek_state)
        self.send_as(msg, self.sysid, COMPANION_COMPID)
        self._next_seek_s = now + SEEK_PERIOD_S

    def hear_shared(self, buf: bytes) -> None:
        """A frame another vehicle shared, delivered in-process (one bridge flying them all)."""
        msg = decode(buf)
        if msg is not None and msg.get_srcSystem() != self.sysid and is_gas_reading(msg):
            with self._lock:
                self.peer_table.reading(msg.get_srcSystem(), float(msg.value), trusted=True)

    def _home_at_arming(self, armed: bool) -> None:
        """Both autopilots set home again where they arm (PX4: where its EKF's altitude has got
        to, 0.47-1.6 m from the old home on PX4 SIH): from arming to disarming the height above
        home counts from the altitude reported on the ground then, not from relative_alt."""
        if armed and self._ground_alts:
            self._home_fixed_amsl_m = self._home_amsl_m = statistics.median(self._ground_alts)
        elif not armed:  # landed (or rebooted): on the ground again, home from its reports
            self._home_fixed_amsl_m = None
            self._home_samples.clear()
            self._ground_alts.clear()

    def _boot_time(self, boot_s: float) -> None:
        """Keep the autopilot's boot time (caller holds the lock); it only runs backwards on a reboot."""
        if boot_s + 1.0 < self._boot_s:
            self.counters.reboots += 1
            self.log(f"{self.name}: the autopilot rebooted (boot time {self._boot_s:.1f} s -> {boot_s:.1f} s)")
        self._boot_s = boot_s

    def state(self) -> VehicleState | None:
        if not self._position_seen.is_set():
            return None
        with self._lock:
            # over the ground, as the positions go: what the envelope and the swarm work in
            ground = self._vel_ned + np.array([*self._bias.bias_ne_mps, 0.0])
            return VehicleState(time_s=self._pos_time_s, pos_ned_m=self._pos_ned.copy(),
                                vel_ned_mps=ground, alt_rel_m=self._alt_rel_m,
                                yaw_rad=self._yaw_rad, armed=self._armed, mode=self._mode,
                                boot_time_s=self._boot_s, yaw_time_s=self._yaw_time_s,
                                yaw_rate_radps=self._yaw_rate_radps, on_ground=self._on_ground)

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def armed(self) -> bool:
        return self._armed

"""FlightProcedures: the flight procedures on top of the command protocol: streams, arming, take-off, the
velocity-following mode (GUIDED / OFFBOARD), landing, return to launch, STATUSTEXT out.

A part of MavlinkVehicle (bridge/link/mavlink_vehicle.py), whose __init__ holds the state
every part shares."""

from __future__ import annotations

import math
import statistics
from typing import Callable

import numpy as np

from gasswarm.mavlink.dialect import M
from gasswarm.bridge.link.telemetry import STREAM_ARRIVALS_KEPT
from gasswarm.bridge.link.vehicle_link import CommandRefused, LinkError, LinkTimeout, TakenOver
from gasswarm.mavlink.flavours import ARDUPILOT, PX4, bridge_modes, down_modes, flying_modes

ATTITUDE_RATE_HZ = 5.0  # only the yaw is used (sensor directions), and it changes slowly
# a command's lost ACK is taken as done by what the vehicle then does (CommandProtocol.command):
STREAM_SEEN_SLACK = 1.5  # its last arrivals' median gap within this factor of the interval asked: at that rate
TAKEOFF_SEEN_FRAC = 0.5  # this far up to the take-off altitude (or in the air by its land detector): taking off
TAKEOFF_SEEN_MIN_M = 2.5  # ... and at least this far: PX4 SIH's altitude wanders 0.5-1.6 m on the ground
HEARTBEATS_TO_DISAGREE = 3  # an accepted mode or arming not shown by this many HEARTBEATs: it is not so


class ForeignMode:
    """A predicate: has a HEARTBEAT heard since it was made (`already`: or the last one before)
    shown the vehicle armed in a mode outside `own`? The first such mode is kept (`mode`): a
    later HEARTBEAT does not take it back. Disarmed is no one's mode: a reboot, a landing.
    `until`: once a HEARTBEAT has shown one of these, `own` no longer holds `passing` (PX4's
    offboard-loss HOLD before its LAND shows is its own; once it lands, a HOLD is a pilot's)."""

    def __init__(self, link: "FlightProcedures", own: set[str], already: bool = False,
                 until: set[str] = frozenset(), passing: set[str] = frozenset()) -> None:
        self.link, self.own, self.mode = link, set(own), None
        self._until, self._passing = until, passing
        self._heard0 = link._heartbeats - (1 if already else 0)

    def __call__(self) -> bool:
        link = self.link
        if self.mode is None and link._heartbeats > self._heard0:
            # the I/O thread sets the mode before it counts the HEARTBEAT: read after the count,
            # it is at least that HEARTBEAT's; read once, so the one kept is the one judged
            mode = link._mode
            if mode in self._until:
                self.own -= self._passing
            if link._armed and mode not in self.own:
                self.mode = mode
        return self.mode is not None


class FlightProcedures:
    def set_mode(self, mode: str) -> None:
        def ask(taken: Callable[[], bool]) -> None:
            self.command(M.MAV_CMD_DO_SET_MODE, *self.flavour.mode_params(mode), done=self._in_mode(mode), stop=taken)
            self._wait_shown(lambda: self._mode == mode, f"mode {mode} in HEARTBEAT", lambda: f"mode {self._mode}")
        self._toward(ask, mode)

    def _own(self, *modes: str) -> set[str]:
        """The modes a vehicle passes through while the bridge flies it towards `modes`: those,
        its velocity mode, and PX4's own TAKEOFF and HOLD (after a take-off, and on an offboard
        loss: a link bad enough to lose the ACKs loses setpoints too, and a GCS's HOLD cannot be
        told from it here, so a HOLD is the bridge's to go on landing)."""
        return {*flying_modes(self.flavour), *modes}

    def _toward(self, ask: Callable[[Callable[[], bool]], None], *modes: str) -> None:
        """`ask` for one of `modes`, given a predicate that says another has the vehicle now.
        Armed in a mode none of the bridge's (`bridge_modes`), it is someone else's already: not
        asked at all. While asking, the first mode a HEARTBEAT shows the vehicle armed in that is
        neither asked, nor the one it leaves, nor one it passes by itself (`_own`) is another's
        (a pilot's, a GCS's, a failsafe's): it ends the retries, each of which could take the
        vehicle back, and what `ask` raised is TakenOver; the runner hands over where a
        LinkTimeout would have it command LAND or RTL over the pilot."""
        f = self.flavour
        doing = f"while the bridge asked for {' or '.join(modes)}"
        before = self._mode
        # the autopilot's own way down is not taken back for the velocity mode (a bridge started
        # again over a vehicle its failsafe is landing)
        down = f.velocity_mode in modes and before in down_modes(f)
        if self._armed and (before not in bridge_modes(f) or down):
            raise TakenOver.of(self.name, f, before, doing)
        seen = ForeignMode(self, self._own(before, *modes))
        try:
            ask(seen)
        except LinkError as e:
            if seen():
                raise TakenOver.of(self.name, f, seen.mode, doing) from e
            raise

    def request_streams(self, wait: bool = True) -> None:
        """SET_MESSAGE_INTERVAL for every stream the bridge needs; wait=False sends them once
        without waiting for the ACKs (asking again while supervising a silent vehicle)."""
        fast_us = 1e6 / self.settings.telemetry_rate_hz
        for msg_id, interval_us in ((M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, fast_us),
                                    (M.MAVLINK_MSG_ID_ATTITUDE, 1e6 / ATTITUDE_RATE_HZ),
                                    # not LOCAL_POSITION_NED: each vehicle's own EKF origin; the
                                    # shared frame comes from GLOBAL_POSITION_INT
                                    (M.MAVLINK_MSG_ID_SYS_STATUS, 1e6),
                                    (M.MAVLINK_MSG_ID_SYSTEM_TIME, 1e6),
                                    # landed_state: on the ground by the autopilot's own land
                                    # detector (PX4 SIH's altitude reads 0.5-1.6 m there)
                                    (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1e6)):
            if wait:
                self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us,
                             done=self._streaming_at(msg_id, interval_us / 1e6))
            else:
                try:
                    self._send_command(M.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us))
                except OSError as e:
                    self.log(f"{self.name}: link write error: {e}")

    def _wait_shown(self, shown: Callable[[], bool], what: str, instead: Callable[[], str]) -> None:
        """After an accepted mode change or arming: wait for the HEARTBEAT to show it, for as
        long as the command's own retries (12 s; 5 s, five HEARTBEATs lost at once, is 1 in
        3,000 on a link losing 20 %) while none comes, but no longer than HEARTBEATS_TO_DISAGREE
        that say otherwise (a pilot's or a failsafe's mode: left to the caller at once)."""
        heard0 = self._heartbeats
        wait_s = max(5.0, self.settings.ack_attempts * self.settings.ack_timeout_s)
        self._wait_for(lambda: shown() or self._heartbeats - heard0 >= HEARTBEATS_TO_DISAGREE, wait_s, what)
        if not shown():
            raise LinkTimeout(f"{self.name}: {what} not shown: {HEARTBEATS_TO_DISAGREE} HEARTBEATs since say "
                              f"{instead()}")

    def _heard_since(self, predicate: Callable[[], bool]) -> Callable[[], bool]:
        """`predicate` on a HEARTBEAT heard from now on: not the last one of a link gone silent."""
        heard0 = self._heartbeats
        return lambda: self._heartbeats > heard0 and predicate()

    def _in_mode(self, *modes: str) -> Callable[[], bool]:
        return self._heard_since(lambda: self._mode in modes)

    def _streaming_at(self, msg_id: int, interval_s: float) -> Callable[[], bool]:
        """Whether the vehicle's `msg_id` has come STREAM_ARRIVALS_KEPT times from now on, their
        median gap within STREAM_SEEN_SLACK of `interval_s` either way: the stream runs at the rate
        asked (a duplicate or a burst parsed at once is one gap of the three; a default rate
        faster or slower is not the one asked)."""
        since_s = self.clock.now()

        def seen() -> bool:
            times = list(self._arrival_times_s.get(msg_id, ()))  # a copy: the I/O thread appends
            if len(times) < STREAM_ARRIVALS_KEPT or times[0] <= since_s:
                return False
            gap_s = statistics.median(b - a for a, b in zip(times, times[1:]))
            return interval_s / STREAM_SEEN_SLACK <= gap_s <= interval_s * STREAM_SEEN_SLACK
        return seen

    def _taking_off(self, altitude_m: float) -> Callable[[], bool]:
        """Armed and climbing: in the air by its own land detector (1 Hz), or half way up and
        above the ground's altitude noise (10 Hz positions: a land detector's "on the ground"
        may be a second old)."""
        up_m = max(TAKEOFF_SEEN_FRAC * altitude_m, TAKEOFF_SEEN_MIN_M)
        return lambda: self._armed and (self._on_ground is False or self._alt_rel_m >= up_m)

    def wait_position(self) -> None:
        if not self.clock.wait(self._position_seen, self.settings.position_timeout_s):
            raise LinkTimeout(f"{self.name}: no GLOBAL_POSITION_INT within {self.settings.position_timeout_s:g} s "
                              "(the autopilot has no position estimate yet)")

    def arm(self) -> None:
        """Arm, retrying a bounded number of times while the autopilot refuses (EKF not ready)."""
        s = self.settings
        for attempt in range(1, s.arm_attempts + 1):
            try:
                # arm() has its own, slower retry for an autopilot that is not ready yet
                self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, retry_rejected=False,
                             done=self._heard_since(lambda: self._armed))
            except CommandRefused as e:
                if attempt == s.arm_attempts:
                    raise
                self.log(f"{self.name}: arming refused ({e.result}{': ' + e.reason if e.reason else ''}); "
                         f"retry {attempt}/{s.arm_attempts - 1} in {s.arm_retry_s:g} s")
                self._wait_vehicle_time(lambda: False, s.arm_retry_s)  # its EKF needs its seconds
                continue
            self._wait_shown(lambda: self._armed, "armed state in HEARTBEAT", lambda: "disarmed")
            return

    def takeoff(self, altitude_m: float) -> None:
        climbing = self._taking_off(altitude_m)
        f = self.flavour
        seen = ForeignMode(self, self._own(self._mode))  # a pilot's mode during the climb: theirs
        if f.takeoff_alt_amsl:  # PX4: AMSL altitude, NaN = here, current yaw
            # from the home set at arming, where it stands (telemetry.py): PX4 SIH's EKF altitude
            # had wandered 1.6 m from the home before, and a take-off to that + 5 m stopped short
            nan = math.nan
            params = (-1, 0, 0, nan, nan, nan, self._home_amsl_m + altitude_m)
        else:
            params = (0, 0, 0, 0, 0, 0, altitude_m)
        try:
            self.command(M.MAV_CMD_NAV_TAKEOFF, *params, done=climbing, stop=seen)
            self._wait_for(lambda: self._alt_rel_m >= 0.95 * altitude_m or seen(), self.settings.takeoff_timeout_s,
                           f"take-off altitude {altitude_m:g} m")
        except LinkTimeout as e:  # where it got to says why: not climbing, or climbing slowly
            if not seen():
                raise LinkTimeout(f"{e} (at {self._alt_rel_m:.1f} m above home, mode {self._mode}, "
                                  f"{'armed' if self._armed else 'disarmed'})") from None
        if seen():
            raise TakenOver.of(self.name, f, seen.mode, "during the take-off")

    def start_setpoints(self) -> None:
        """Start the setpoint stream at zero velocity and enter the velocity-following mode
        (PX4: after the warm-up it needs). Also the way back in after PX4's offboard-loss HOLD."""
        self.command_velocity(np.zeros(3))
        self._streaming = True
        self._io.call_soon(self._restart_stream)
        if self.flavour is PX4:
            deadline = self.clock.now() + self.settings.offboard_warmup_s
            while self.clock.now() < deadline:  # keep the zero command fresh while PX4 warms up
                self.command_velocity(np.zeros(3))
                self.clock.sleep(0.1)
            self.set_mode("OFFBOARD")

    def prepare_flight(self, altitude_m: float, ready: Callable[[], None] | None = None) -> None:
        self.request_streams()
        self.wait_position()
        if ready is not None:  # the caller's last check before arming (every peer heard); raises to stop
            ready()
        if self.flavour is ARDUPILOT:
            self.set_mode("GUIDED")
        self.arm()
        self.takeoff(altitude_m)
        self.start_setpoints()

    def announce(self, text: str, severity: int = M.MAV_SEVERITY_NOTICE) -> None:
        """A STATUSTEXT from the bridge on this vehicle's link: the autopilot routes it on to its
        other links (a GCS shows it), a router or MAVProxy passes it on too. 50 characters."""
        try:
            self._send("statustext_send", severity, text.encode()[:50])
        except OSError as e:
            self.log(f"{self.name}: link write error: {e}")

    def return_to_launch(self) -> None:
        # the zero-velocity stream runs until the autopilot has taken the command: stopping it
        # first would let PX4's offboard-loss failsafe race the RTL on a slow link
        try:
            if self.flavour is PX4:
                # at home already, PX4's RTL shows LAND; landing before it, that is not the RTL's doing
                modes = ("RTL",) if self._mode == self.flavour.land_mode else ("RTL", self.flavour.land_mode)
                self._toward(lambda taken: self.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, done=self._in_mode(*modes),
                                                        stop=taken), *modes)
            else:
                self.set_mode("RTL")
        finally:
            self._streaming = False

    def land(self, wait: bool = True) -> None:
        try:  # as in return_to_launch: keep streaming zero until LAND is accepted
            if self.flavour is PX4:
                nan = math.nan
                land = self.flavour.land_mode
                self._toward(lambda taken: self.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, nan, nan, nan, nan,
                                                        done=self._in_mode(land), stop=taken), land)
            else:
                self.set_mode(self.flavour.land_mode)
        finally:
            self._streaming = False
        if wait:
            self.wait_disarmed()

    def wait_disarmed(self, timeout_s: float | None = None) -> None:
        """Wait (bounded) for the vehicle to land and disarm, after LAND or RTL; a pilot's mode
        meanwhile (one that aborts the landing) is TakenOver, at once."""
        f = self.flavour
        down = set(down_modes(f))
        seen = ForeignMode(self, bridge_modes(f), already=True, until=down, passing=set(flying_modes(f)) - {f.velocity_mode})
        self._wait_for(lambda: not self._armed or seen(), timeout_s or self.settings.land_timeout_s,
                       "landed and disarmed")
        if self._armed and seen():
            raise TakenOver.of(self.name, f, seen.mode, "while landing")

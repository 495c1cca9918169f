"""SetpointStream: the periodic sends: GCS heartbeat and TIMESYNC at 1 Hz, velocity setpoints at
`setpoint_rate_hz` (zero when the controller's command is older than `command_max_age_s`),
and a decision's setpoint sent at once.

A part of MavlinkVehicle (bridge/link/mavlink_vehicle.py), whose __init__ holds the state
every part shares."""

from __future__ import annotations

import math
import time

import numpy as np

from gasswarm.mavlink.dialect import M
from gasswarm.mavlink.dialect import VELOCITY_TYPE_MASK

TRIGGERED_BACKSTOP = 1.2  # periods after a triggered setpoint before the stream sends again
# a silence of the setpoint stream this fraction of the autopilot's setpoint timeout is
# counted as a gap: on a lossy link the autopilot's gap is ours plus the setpoints lost on
# either side (PX4 on the mock, 20 % loss + 200 ms: it went to HOLD with no gap counted here)
STREAM_GAP_FRACTION = 0.5


class SetpointStream:
    def _tick(self) -> None:
        """The periodic sends (I/O loop): heartbeat, TIMESYNC, the setpoint stream."""
        self._tick_handle = None
        if self._closed.is_set():
            return
        s = self.settings
        now = self.clock.now()
        try:
            if now >= self._next_hb_s:
                self._send("heartbeat_send", M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
                self._next_hb_s = max(self._next_hb_s + 1.0, now)
            if now >= self._next_ts_s:
                self._send("timesync_send", 0, max(int(now * 1e9), 1))
                self._next_ts_s = max(self._next_ts_s + s.timesync_period_s, now)
            if self._seek_state is not None and now >= self._next_seek_s:
                self._send_seek_state(now)
            if self._streaming and now >= self._next_sp_s:
                self._send_setpoint(now)
                self._next_sp_s = max(self._next_sp_s + 1.0 / s.setpoint_rate_hz, now)
        except OSError as e:
            self.log(f"{self.name}: link write error: {e}")
        finally:  # whatever failed, the stream goes on: it is what stops a vehicle safely
            # a triggered setpoint (command_velocity(send_now)) moves _next_sp_s on from
            # another thread: the timer then finds nothing due and waits again
            wake = min(self._next_hb_s, self._next_ts_s, self._next_sp_s if self._streaming else math.inf,
                       self._next_seek_s if self._seek_state is not None else math.inf)
            self._tick_handle = self._io.call_later(self.clock.wall(max(wake - self.clock.now(), 0.0005)),
                                                    self._tick)

    def _wake(self) -> None:
        """The periodic sends now (I/O loop): something new is due; one timer chain, not two."""
        if self._tick_handle is not None:
            self._tick_handle.cancel()
        self._tick()

    def _restart_stream(self) -> None:
        """A new stream (I/O loop): its first setpoint goes now."""
        self._next_sp_s = self.clock.now()
        if self._tick_handle is not None:
            self._tick_handle.cancel()
        self._tick()

    def _send_setpoint(self, now: float) -> None:
        with self._lock:
            vel, age, cmd_wall = self._cmd_vel.copy(), now - self._cmd_time_s, self._cmd_wall_s
            self._cmd_wall_s = None
        if age > self.settings.command_max_age_s and np.any(vel):  # a stale stop is still a stop
            vel = np.zeros(3)
            if not self._stale:
                self._stale = True
                self.log(f"{self.name}: no command for {age:.1f} s, sending zero velocity")
            self.counters.stale_commands += 1
        else:
            self._stale = False
        vel = self._outgoing(vel)
        boot_ms = int(self._boot_s * 1000) & 0xFFFFFFFF
        # yaw rate 0: hold the heading (the sensor ring keeps its bearing on both autopilots)
        self._send("set_position_target_local_ned_send", boot_ms, self.sysid, self.compid,
                   M.MAV_FRAME_LOCAL_NED, VELOCITY_TYPE_MASK, 0, 0, 0,
                   float(vel[0]), float(vel[1]), float(vel[2]), 0, 0, 0, 0, 0)
        self.counters.setpoints_sent += 1
        timeout_s = self.flavour.setpoint_timeout_s if self.flavour else 1.0
        if self._last_setpoint_s is not None and now - self._last_setpoint_s > STREAM_GAP_FRACTION * timeout_s:
            # maybe long enough for the autopilot to give up on us (PX4: HOLD): the runner may
            # take it back
            self.counters.stream_gaps += 1
            self.log(f"{self.name}: the setpoint stream was silent for {now - self._last_setpoint_s:.1f} s")
        self._last_setpoint_s = now
        self.last_setpoint_wall_s = time.perf_counter()  # for latency measurements
        if cmd_wall is not None:
            self.counters.command_to_setpoint_s.append(self.last_setpoint_wall_s - cmd_wall)

    def _outgoing(self, vel: np.ndarray) -> np.ndarray:
        """The setpoint as it leaves: a stop is a stop; anything else is flown against the
        autopilot's own (biased) velocity estimate, then held to the envelope's hard bounds
        (a GPS walking at 0.95 m/s passed as bias, and a 5 m/s command left at 5.95)."""
        if not np.all(np.isfinite(vel)):  # whoever called command_velocity: never NaN on the wire
            if not self._nonfinite_said:
                self._nonfinite_said = True
                self.log(f"{self.name}: a non-finite velocity {vel.tolist()} was asked: sending a stop")
            return np.zeros(3)
        if not np.any(vel):
            return vel
        vel = vel.copy()
        vel[:2] -= self._bias.bias_ne_mps
        s = self.settings
        if s.max_speed_mps is not None:
            h = float(np.hypot(vel[0], vel[1]))
            if h > s.max_speed_mps:
                vel[:2] *= s.max_speed_mps / h
        if s.max_climb_mps is not None:
            vel[2] = float(np.clip(vel[2], -s.max_climb_mps, s.max_climb_mps))
        return vel

    def command_velocity(self, vel_ned_mps: np.ndarray, send_now: bool = False,
                         input_wall_s: float | None = None) -> None:
        """Set the streamed velocity; `send_now` sends it at once instead of at the next period
        (the setpoint follows the decision without waiting). `input_wall_s`: perf_counter() time
        the decision's inputs were read, for the sensor-to-setpoint latency counter."""
        with self._lock:
            self._cmd_vel = np.asarray(vel_ned_mps, dtype=float).copy()
            self._cmd_time_s = self.clock.now()
            self._cmd_wall_s = input_wall_s
        if send_now and self._streaming:
            # sent from the caller's thread: handing it to the I/O loop would cost a GIL
            # hand-over (up to the 5 ms switch interval). The periodic stream is the backstop:
            # quiet while fresh commands arrive on time, it keeps setpoints flowing if they stop
            now = self.clock.now()
            try:
                self._send_setpoint(now)
            except OSError as e:
                self.log(f"{self.name}: link write error: {e}")
            self._next_sp_s = now + TRIGGERED_BACKSTOP / self.settings.setpoint_rate_hz

    def stop_setpoints(self) -> None:
        """Stop streaming (the autopilot's own mode, or its pilot, has the vehicle now)."""
        self._streaming = False
        self._last_setpoint_s = None

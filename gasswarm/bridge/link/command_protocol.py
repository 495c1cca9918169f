"""CommandProtocol: cOMMAND_LONG and its COMMAND_ACK: bounded retries on no answer or TEMPORARILY_REJECTED,
and waits that time out on the autopilot's own clock.

A part of MavlinkVehicle (bridge/link/mavlink_vehicle.py), whose __init__ holds the state
every part shares."""

from __future__ import annotations

from typing import Callable


from gasswarm.mavlink.dialect import M
from gasswarm.bridge.link.vehicle_link import CommandRefused, LinkTimeout
from gasswarm.mavlink.dialect import command_name, result_name

# a flight procedure's timeout counts the autopilot's own seconds, but at most this many times
# as many of the bridge's: an autopilot whose time stands still (hung) still ends the wait
VEHICLE_TIME_SLACK = 4.0
# a refusal of a command sent again after no ACK: this long for the vehicle to be seen doing it
# (a 1 Hz landed state heard three times, a climb 2.5 m up) before the refusal stands
REFUSED_DONE_WAIT_S = 3.0


class CommandProtocol:
    def command(self, command: int, *params: float, timeout_s: float | None = None,
                retry_rejected: bool = True, done: Callable[[], bool] | None = None,
                stop: Callable[[], bool] | None = None) -> None:
        """COMMAND_LONG, waiting for its COMMAND_ACK; raises CommandRefused or LinkTimeout.

        Sent again (bounded by ack_attempts) when no ACK comes or the autopilot answers
        TEMPORARILY_REJECTED ("try again later"); every command we send is idempotent.
        `done`: the vehicle's own messages say the command took effect (the mode in a HEARTBEAT
        since it was sent): then an ACK lost on the way back ends the retries as an ACCEPTED
        would (eight lost round trips in a row, 1 in 3,500 at 20 % loss each way, failed a CI
        run's vehicle that had landed as told), and so does a refusal of the command sent again
        (ArduCopter refuses a second take-off once in the air) once `done` holds within
        REFUSED_DONE_WAIT_S. `stop`: another has the vehicle now (a pilot's mode): not sent again,
        which would take it back from them; LinkTimeout (unless done after all), for the caller to tell."""
        s = self.settings
        name = command_name(command)
        timeout_s = s.ack_timeout_s if timeout_s is None else timeout_s
        rejected = unanswered = False
        for attempt in range(s.ack_attempts):
            if attempt:
                self.counters.command_retries += 1
            with self._ack_cond:
                gen = self._acks.get(command, (0, 0))[0]
            self._send_command(command, params, confirmation=attempt)
            result = self._wait_ack(command, gen, timeout_s)
            if result is None:
                unanswered = True
                if done is not None and done():
                    self._inferred(name, "no COMMAND_ACK")
                    return
                if stop is not None and stop():
                    return self._stopped(name, attempt, done)
                continue
            if result == M.MAV_RESULT_ACCEPTED:
                return
            if result == M.MAV_RESULT_TEMPORARILY_REJECTED and retry_rejected:
                if stop is not None and stop():
                    return self._stopped(name, attempt, done)
                rejected = True
                self.clock.sleep(0.5)
                continue
            why = self._recent_statustext()  # before the wait below: the refusal's reason
            if unanswered and done is not None and self._wait_vehicle_time(done, max(timeout_s, REFUSED_DONE_WAIT_S)):
                self._inferred(name, f"{result_name(result)} when sent again after no COMMAND_ACK")
                return
            raise CommandRefused(self.name, name, result_name(result), why)
        if rejected:
            raise CommandRefused(self.name, name, "MAV_RESULT_TEMPORARILY_REJECTED", self._recent_statustext())
        raise LinkTimeout(f"{self.name}: no COMMAND_ACK for {name} after {s.ack_attempts} attempts "
                          f"of {timeout_s:g} s")

    def _stopped(self, name: str, attempt: int, done: Callable[[], bool] | None) -> None:
        """`stop` held: done after all (the last attempt took), or not sent again: LinkTimeout."""
        if done is not None and done():
            self._inferred(name, "no COMMAND_ACK")
            return
        raise LinkTimeout(f"{self.name}: {name} not sent again after {attempt + 1} attempt(s): another has the "
                          "vehicle")

    def _inferred(self, name: str, why: str) -> None:
        self.counters.acks_inferred += 1
        self.log(f"{self.name}: {why} for {name}, but the vehicle shows it done")

    def _send_command(self, command: int, params, confirmation: int = 0) -> None:
        """One COMMAND_LONG, its params padded to 7; not waiting for the ACK."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self._send("command_long_send", self.sysid, self.compid, command, min(confirmation, 255), *p)

    def _wait_ack(self, command: int, gen: int, timeout_s: float) -> int | None:
        deadline = self.clock.now() + timeout_s
        with self._ack_cond:
            while True:
                g, result = self._acks.get(command, (0, 0))
                if g > gen and result != M.MAV_RESULT_IN_PROGRESS:
                    return result
                remaining = deadline - self.clock.now()
                if remaining <= 0:
                    return None
                self._ack_cond.wait(self.clock.wall(remaining))

    def _recent_statustext(self, within_s: float = 3.0) -> str:
        now = self.clock.now()
        texts = [t for (ts, _, t) in self.counters.statustexts if now - ts <= within_s]
        return texts[-1] if texts else ""

    def _wait_vehicle_time(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait until `predicate` holds or `timeout_s` of the autopilot's time has passed (its boot
        time, from its messages) and as much of the bridge's; False if it timed out. A lockstep
        SITL on a busy machine can run slower than the bridge's clock, and a timeout on the
        bridge's clock alone would fail a vehicle that is merely slow. Bounded by
        VEHICLE_TIME_SLACK times `timeout_s` of the bridge's clock."""
        start, boot0 = self.clock.now(), self._boot_s
        while not predicate():
            elapsed = self.clock.now() - start
            vehicle_elapsed = self._boot_s - boot0  # negative after a reboot: the bound ends it
            if elapsed > timeout_s * VEHICLE_TIME_SLACK or (elapsed > timeout_s and vehicle_elapsed > timeout_s):
                return False
            self.clock.sleep(0.05)
        return True

    def _wait_for(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        if not self._wait_vehicle_time(predicate, timeout_s):
            raise LinkTimeout(f"{self.name}: {what} not reached within {timeout_s:g} s of the autopilot's time")

"""A controller that hangs (a bug, a stuck inference) blocks the control loop every vehicle's
decisions share. The links run on their own loop: they keep streaming, zero velocity once the
last command is older than command_max_age_s, so every vehicle hovers instead of flying on or
tripping its autopilot's setpoint timeout; when the controller comes back the swarm flies on.
Silent for longer than flight.control_stall_s, the seek is given up and every vehicle lands."""

import time

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.bridge.mission import AT_SOURCE
from gasswarm.config import parse_scenario
from hil_tests.helpers import demo_config

SPEEDUP = 5.0  # demo_config's


class HangsOnce:
    """Hangs once, at its at_call-th decision or the first after it at which `ready()` holds
    (every vehicle seeking: on a loaded machine a take-off can end after the 20th decision of
    the first vehicle, and a vehicle that starts its seek after the hang never sees it)."""

    def __init__(self, inner, at_call: int, hang_s: float, ready) -> None:
        self.inner, self.at_call, self.hang_s, self.ready, self.calls = inner, at_call, hang_s, ready, 0
        self.hung = False

    def decide(self, frame, state):
        self.calls += 1
        if not self.hung and self.calls >= self.at_call and self.ready():
            self.hung = True
            time.sleep(self.hang_s / SPEEDUP)  # blocks the loop's thread, as a real hang would
        return self.inner.decide(frame, state)


def fly_with_a_hang(tmp_path, hang_s: float):
    class HungRunner(SwarmRunner):
        def _build_runs(self, autopilots):
            super()._build_runs(autopilots)
            seeking = lambda: all(r.phase == "seeking" for r in self.runs)  # noqa: E731
            self.runs[0].controller = HangsOnce(self.runs[0].controller, at_call=20, hang_s=hang_s, ready=seeking)

    messages = []
    summary = HungRunner(parse_scenario(demo_config("ardupilot", tmp_path)), live=False, log=messages.append).run()
    return summary, messages


def test_a_hung_controller_stops_the_swarm_on_streamed_zeros_then_it_flies_on(tmp_path):
    summary, messages = fly_with_a_hang(tmp_path, hang_s=6.0)  # twice ArduPilot's GUID_TIMEOUT
    for v, ap in zip(summary["vehicles"], summary["autopilot"]["vehicles"]):
        assert v["error"] is None and v["outcome"] in AT_SOURCE, (v, messages)
        # every vehicle was stopped by its own link's watchdog, not by its autopilot's timeout
        assert v["link_counters"]["stale_commands"] >= 30, v
        # and no gap reached GUID_TIMEOUT (3 s). Tighter bounds are a speed test: at speed-up 5,
        # with two busy processes beside `make test` (load average 6), one gap was 2.0 s
        assert ap["setpoint_timeouts"] == 0 and ap["max_setpoint_gap_s"] < 3.0, ap
    for name in ("alpha", "bravo", "charlie"):
        assert any(m.startswith(f"{name}: no command for") and "sending zero velocity" in m for m in messages)


def test_a_controller_hung_beyond_control_stall_s_lands_every_vehicle(tmp_path):
    summary, messages = fly_with_a_hang(tmp_path, hang_s=16.0)  # control_stall_s: 10 s
    for v, ap in zip(summary["vehicles"], summary["autopilot"]["vehicles"]):
        assert v["outcome"] == "error" and "the control loop has not run for" in v["error"], v
        assert any(m == f"{v['vehicle']}: commanded to land" for m in messages), messages
        assert ap["setpoint_timeouts"] == 0, ap  # zeros streamed until LAND was accepted

"""The runner's seek loop and link supervision against a stand-in link and sensor board (no
sockets): tick timing with a sensor-triggered loop, the envelope's time step, PX4's HOLD, and
the heading's age. Issue 16, items 1, 3 and 5."""

import asyncio
import json
import math
import threading

import numpy as np
import pytest

from gasswarm.mavlink.flavours import ARDUPILOT, PX4
from gasswarm.bridge.outputs.flight_log import FlightLog
from gasswarm.bridge.link.settings import LinkCounters
from gasswarm.bridge.mission import Phase
from gasswarm.bridge.runner import SwarmRunner
from gasswarm.bridge.vehicle_run import VehicleRun
from gasswarm.bridge.safety_envelope import SafetyEnvelope
from gasswarm.core.envelope_limits import EnvelopeLimits
from gasswarm.sensors.sensor_array import SensorArray
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.config import parse_scenario
from gasswarm.core.command import Command
from tests.helpers import demo_dict

SPEEDUP = 2.0  # 43 Hz frames stay 86 Hz of wall time: a loaded machine keeps up


class StandInLink:
    """What the runner reads of a link, with a vehicle hovering at (0, 0) at 5 m."""

    def __init__(self, clock, flavour=ARDUPILOT, mode=None, yaw=0.0) -> None:
        self.clock, self.flavour, self.sysid, self.latency_s = clock, flavour, 1, 0.0
        self.mode = mode or flavour.velocity_mode
        self.armed, self.yaw, self.yaw_time_s = True, yaw, None  # None: fresh on every read
        self.counters = LinkCounters()
        self.sent: list[tuple[float, np.ndarray]] = []
        self.setpoints_started = 0

    seconds_since_heartbeat = 0.1
    seconds_since_position = 0.05

    def state(self):
        now = self.clock.now()
        return VehicleState(now, np.array([0.0, 0.0, -5.0]), np.zeros(3), 5.0, self.yaw, self.armed, self.mode,
                            yaw_time_s=now if self.yaw_time_s is None else self.yaw_time_s)

    def command_velocity(self, vel, send_now=False, input_wall_s=None):
        self.sent.append((self.clock.now(), np.asarray(vel, dtype=float).copy()))

    def peers(self):  # one bridge for all: no vehicle heard that it does not fly
        return {}

    def start_setpoints(self):
        self.setpoints_started += 1
        self.mode = self.flavour.velocity_mode


class StubBoard(SensorArray):
    """A sensor board that sends frames at `rate_hz` until `silent_after_s` (vehicle s)."""

    supports_frame_events = True

    def __init__(self, clock, rate_hz=43.0, silent_after_s=5.0) -> None:
        super().__init__(SensorGeometry.ring(6, 0.25))
        self.clock, self.rate_hz, self.silent_after_s = clock, rate_hz, silent_after_s
        self._listeners, self._stop = [], threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def add_frame_listener(self, fn):
        self._listeners.append(fn)
        if not self._thread.is_alive():
            self._thread.start()

    def _run(self):
        while not self._stop.is_set() and self.clock.now() < self.silent_after_s:
            for fn in self._listeners:
                fn()
            self.clock.sleep(1.0 / self.rate_hz)

    def _sample(self, state, time_s):
        return np.full(6, 10.0), np.ones(6, dtype=bool)

    def close(self):
        self._stop.set()


class Zigzag:
    """Asks for +3 and -3 m/s north in turn: the envelope's acceleration limit does the rest."""

    def __init__(self):
        self.calls = 0

    def decide(self, frame, state):
        self.calls += 1
        return Command(vel_ne_mps=(3.0 if self.calls % 2 else -3.0, 0.0))


def runner_with(tmp_path, link, array, controller, **flight):
    data = demo_dict()
    data["flight"].update(flight)
    data["output"]["dir"] = str(tmp_path)
    runner = SwarmRunner(parse_scenario(data), live=False, log=lambda m: None)
    runner.clock.speedup = SPEEDUP  # vehicle time runs SPEEDUP times faster than the wall
    link.clock = array.clock = runner.clock
    runner.guidance.flight_log = FlightLog(tmp_path / "log.jsonl", "jsonl")
    run = VehicleRun("alpha", link, array, controller, envelope=SafetyEnvelope(EnvelopeLimits(max_accel_mps2=5.0)))
    run.phase = Phase.SEEKING
    runner.runs.append(run)  # the list the guidance loop and the picture hold
    return runner, run


def test_a_silent_sensor_board_cannot_hold_off_an_abort(tmp_path):
    """Frames at 43 Hz until t = 5 s, abort at t = 6 s: before, next_tick ran ~4 s ahead of the
    clock per second flown and the abort was seen at t = 22 s; now within one control period."""
    clock_link = StandInLink(None)
    board = StubBoard(None)
    runner, run = runner_with(tmp_path, clock_link, board, Zigzag(), control_trigger="sensor",
                              control_rate_hz=10.0, max_flight_time_s=60.0)
    start = runner.clock.now()
    timer = threading.Timer(runner.clock.wall(6.0), runner.abort.set)
    timer.start()
    try:
        asyncio.run(runner._seek(run))
    finally:
        timer.cancel()
        board.close()
    assert run.outcome == "aborted"
    assert runner.clock.now() - start < 6.0 + 1.5  # before: 22 s; a loaded machine's scheduling is slack
    times = np.array([t for t, _ in clock_link.sent])
    assert np.sum(times - start < 5.0) > 5.0 * 10 * 1.3  # more than the timer alone: it acted on frames
    after = np.diff(times[times - start > 5.2])
    # silent board: still the control rate (the median: one late wake-up on a loaded machine is no rate)
    assert len(after) > 0 and np.median(after) < 0.15 and after.max() < 1.0


def test_the_acceleration_limit_uses_the_time_that_passed(tmp_path):
    """Ticks at 43 Hz: the envelope used to get dt = 0.1 s each time, 4-5x looser than set."""
    link = StandInLink(None)
    board = StubBoard(None, silent_after_s=3.0)
    runner, run = runner_with(tmp_path, link, board, Zigzag(), control_trigger="sensor", control_rate_hz=10.0,
                              max_flight_time_s=3.0)
    try:
        asyncio.run(runner._seek(run))
    finally:
        board.close()
    runner.guidance.flight_log.close()
    # the flight log's time is the tick's own (the one the envelope used), to the millisecond
    rows = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    t = np.array([r["t_s"] for r in rows])
    v = np.array([r["cmd_vn_mps"] for r in rows])
    dv, dt = np.abs(np.diff(v)), np.diff(t)
    fast = dt < 0.06  # triggered by a frame, not by the 10 Hz timer
    assert fast.sum() > 20
    assert np.all(dv <= 5.0 * (dt + 0.0011) + 2e-4)  # max_accel_mps2 5 over the real time step
    assert dv[fast].max() < 0.35  # the old dt = 0.1 s allowed 0.5 m/s on every tick


def supervise(runner, run, now):
    return asyncio.run(runner.supervisor.supervise(run, run.link.state(), now))


def test_a_px4_hold_the_bridge_did_not_cause_is_a_hand_over(tmp_path):
    link = StandInLink(None, PX4, mode="HOLD")
    runner, run = runner_with(tmp_path, link, StubBoard(None), Zigzag())
    assert supervise(runner, run, runner.clock.now()) == "mode_changed"
    assert link.setpoints_started == 0  # before: forced into OFFBOARD


def test_a_px4_hold_after_a_recorded_outage_is_taken_back(tmp_path):
    link = StandInLink(None, PX4)
    runner, run = runner_with(tmp_path, link, StubBoard(None), Zigzag())
    now = runner.clock.now()
    link.seconds_since_position = 5.0  # telemetry gone: the bridge records an outage
    assert supervise(runner, run, now) is False and run.link_lost_since_s is not None
    link.seconds_since_position, link.mode = 0.05, "HOLD"  # back, in PX4's offboard-loss HOLD
    assert supervise(runner, run, now + 3.0) is False  # this tick re-enters OFFBOARD
    assert link.setpoints_started == 1
    assert supervise(runner, run, now + 3.1) is True  # and flies on
    link.mode = "HOLD"  # a later HOLD, with no outage since the one taken back: a hand-over
    assert supervise(runner, run, now + 4.0) == "mode_changed"
    assert link.setpoints_started == 1


def test_a_setpoint_stream_gap_counts_as_an_outage(tmp_path):
    link = StandInLink(None, PX4, mode="HOLD")
    runner, run = runner_with(tmp_path, link, StubBoard(None), Zigzag())
    link.counters.stream_gaps = 1  # the link found its stream silent past COM_OF_LOSS_T
    assert supervise(runner, run, runner.clock.now()) is False  # re-entering OFFBOARD, not a hand-over
    assert link.setpoints_started == 1


@pytest.mark.parametrize("yaw,yaw_time_s,ok", [(math.nan, -math.inf, False),  # no ATTITUDE yet
                                                (0.3, -5.0, False),  # 5 s old
                                                (0.3, None, True)])  # fresh
def test_without_a_fresh_heading_the_vehicle_holds(tmp_path, yaw, yaw_time_s, ok):
    link = StandInLink(None, yaw=yaw)
    link.yaw_time_s = yaw_time_s
    runner, run = runner_with(tmp_path, link, StubBoard(None), Zigzag())
    now = runner.clock.now()
    assert runner.supervisor.heading_known(run, link.state(), now) is ok
    if not ok:
        assert np.all(link.sent[-1][1] == 0.0) and run.no_heading


def test_a_seek_given_up_keeps_the_end_its_vehicle_s_thread_gave_it():
    """A hung controller's loop, back after its vehicle was sent away and the run ended, finds
    the abort: its 'aborted' must not overwrite the stall its thread recorded (a loaded CI run)."""
    from types import SimpleNamespace

    async def fly(r, leg):
        return "aborted"

    runner = SimpleNamespace(guidance=SimpleNamespace(fly=fly))
    given_up = SimpleNamespace(abandoned=True, outcome=None, controller=None)
    asyncio.run(SwarmRunner._seek(runner, given_up))
    assert given_up.outcome is None
    flown = SimpleNamespace(abandoned=False, outcome=None, controller=None)
    asyncio.run(SwarmRunner._seek(runner, flown))
    assert flown.outcome == "aborted"


def test_a_pilot_s_mode_during_px4_s_way_back_into_offboard_is_a_hand_over(tmp_path):
    from gasswarm.bridge.link.vehicle_link import TakenOver

    class TakenDuringReentry(StandInLink):
        def start_setpoints(self):
            self.mode = "POSCTL"
            raise TakenOver("alpha", "POSCTL", "OFFBOARD", "mode_changed")

    link = TakenDuringReentry(None, PX4)
    runner, run = runner_with(tmp_path, link, StubBoard(None), Zigzag())
    link.counters.stream_gaps = 1  # an outage: its HOLD is taken back...
    link.mode = "HOLD"
    assert supervise(runner, run, runner.clock.now()) == "mode_changed"  # ...but a pilot took it meanwhile


def test_a_vehicle_taken_over_while_the_bridge_asks_for_a_mode_is_left_to_its_pilot(tmp_path):
    """Before, the LinkTimeout of a mode wait a pilot's mode had ended reached the runner's
    safe state, which commanded LAND (or RTL) over the pilot's takeover."""
    from gasswarm.bridge.link.vehicle_link import TakenOver

    class TakenAtOffboard(StandInLink):
        commanded: list = []

        def connect(self):
            pass

        def prepare_flight(self, altitude_m, ready=None):  # up, then a pilot's POSCTL at OFFBOARD's entry
            self.mode = "POSCTL"
            raise TakenOver("alpha", "POSCTL", "OFFBOARD", "mode_changed")

        def stop_setpoints(self):
            self.commanded.append("stop_setpoints")

        def land(self, wait=True):
            self.commanded.append("land")

        def return_to_launch(self):
            self.commanded.append("rtl")

    link = TakenAtOffboard(None, PX4)
    runner, run = runner_with(tmp_path, link, StubBoard(None), Zigzag())
    run.phase = Phase.WAITING
    runner._fly(run)
    assert run.phase == Phase.HANDED_OVER and run.outcome == "mode_changed" and not run.error
    assert run.handed_over == "POSCTL"
    assert link.commanded == ["stop_setpoints"]  # no LAND, no RTL over the pilot


def test_a_control_loop_that_cannot_keep_its_rate_says_so(tmp_path):
    """A decide that takes 0.3 s of vehicle time: the vehicle ticks ~3 times a second, asked 10
    (what 250 vehicles on one bridge did on this machine); the operator is told, the summary's
    figure is the slowest window's."""
    import time as _time

    class Slow(Zigzag):
        def decide(self, frame, state):
            _time.sleep(0.15)  # wall: 0.3 s of vehicle time at SPEEDUP 2; a loaded machine only slows it more
            return super().decide(frame, state)

    link = StandInLink(None)
    board = StubBoard(None, silent_after_s=1e9)
    runner, run = runner_with(tmp_path, link, board, Slow(), max_flight_time_s=13.0)
    said = []
    runner.guidance.control_rate.log = said.append
    try:
        asyncio.run(runner._seek(run))
    finally:
        board.close()
    assert run.outcome == "timeout"
    assert any(m.startswith("CONTROL LOOP BEHIND: 1 vehicle tick") for m in said), said
    assert runner.guidance.control_rate.worst_hz < 8.0


def test_no_safe_state_is_commanded_over_a_pilot(tmp_path):
    """A failure path's safe state on a vehicle armed in a pilot's mode: the link refuses to ask
    (TakenOver, flight_procedures.py); the runner says so and commands nothing else."""
    from gasswarm.bridge.link.vehicle_link import TakenOver

    class InLoiter(StandInLink):
        def land(self, wait=True):
            raise TakenOver.of("alpha", ARDUPILOT, "LOITER", "while the bridge asked for LAND")

        def return_to_launch(self):
            raise AssertionError("RTL over a pilot")

    link = InLoiter(None, mode="LOITER")
    runner, run = runner_with(tmp_path, link, StubBoard(None), Zigzag())
    runner._safe_state(run)
    said = runner.messages
    assert any("taken over in LOITER" in m and "no safe state commanded over it" in m for m in said), said


def test_a_vehicle_hovering_at_the_source_in_a_pilot_s_mode_is_theirs(tmp_path):
    """on_source hover: a pilot's LOITER (or the autopilot's LAND) ends the hover as a hand-over;
    PX4's own HOLD (an offboard loss) does not: the bridge lands it once the others are done."""
    from gasswarm.bridge.link.vehicle_link import TakenOver

    for flavour, mode, taken in ((ARDUPILOT, "LOITER", True), (ARDUPILOT, "LAND", True), (PX4, "HOLD", False)):
        link = StandInLink(None, flavour, mode=mode)
        runner, run = runner_with(tmp_path, link, StubBoard(None), Zigzag(), on_source="hover")
        from types import SimpleNamespace

        runner.runs.append(SimpleNamespace(phase=Phase.SEEKING))  # another still seeking: it hovers
        timer = threading.Timer(0.5, runner.abort.set)  # the others' seeks, ended by an abort
        timer.start()
        try:
            if taken:
                with pytest.raises(TakenOver, match=f"taken over in {mode} while hovering"):
                    runner._on_source(run)
            else:
                assert runner._on_source(run) == runner.cfg.safety.safe_action  # hovered until the abort
        finally:
            timer.cancel()


def test_an_abort_while_a_decision_waits_for_its_turn_sends_no_setpoint(tmp_path, monkeypatch):
    """On the timer a decision waits a loop turn for its group's (bridge/fleet_tick.py): an
    abort in that turn ends the seek before the decision is sent."""
    from gasswarm.bridge.fleet_tick import FleetDecisions
    from gasswarm.controllers.vector_sum import VectorSumController

    link, board = StandInLink(None), StubBoard(None, silent_after_s=0.0)  # sampled on the timer
    board.supports_frame_events = False
    runner, run = runner_with(tmp_path, link, board, VectorSumController(board.geometry), max_flight_time_s=60.0)
    real = FleetDecisions._decide_asked
    turns = []

    def abort_in_the_turn(self):
        turns.append(len(link.sent))
        if len(turns) == 3:
            runner.abort.set()  # the operator's Ctrl-C, landed in the decision's turn
        real(self)

    monkeypatch.setattr(FleetDecisions, "_decide_asked", abort_in_the_turn)
    asyncio.run(runner._seek(run))
    assert run.outcome == "aborted" and len(turns) == 3
    assert len(link.sent) == 2  # the first two decisions sent, the third not


def test_on_its_own_sensor_frames_a_vehicle_decides_alone_with_no_turn_to_wait(tmp_path, monkeypatch):
    from gasswarm.bridge.fleet_tick import FleetDecisions
    from gasswarm.controllers.vector_sum import VectorSumController

    def no_batch(*a, **k):
        raise AssertionError("a vehicle on its own frames waited for a batch")

    monkeypatch.setattr(FleetDecisions, "decide", no_batch)
    link, board = StandInLink(None), StubBoard(None, silent_after_s=1.0)
    runner, run = runner_with(tmp_path, link, board, VectorSumController(board.geometry), control_trigger="sensor",
                              max_flight_time_s=1.5)
    try:
        asyncio.run(runner._seek(run))
    finally:
        board.close()
    assert run.outcome == "timeout" and len(link.sent) > 5

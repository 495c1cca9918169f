"""After the disarming HEARTBEAT the runner waits (bounded) for the position of the touchdown,
and the land detector's on-ground where the autopilot reports one, before it records where and
how the vehicle ended."""

from types import SimpleNamespace

from gasswarm.bridge.runner import POSITION_AFTER_S, SwarmRunner


class FakeClock:
    def __init__(self):
        self.t = 50.0

    def now(self):
        return self.t

    def sleep(self, s):
        self.t += s


class Link:
    def __init__(self, clock, fresh_after_s, on_ground_after_s=None):
        self.clock, self.fresh_after_s, self.on_ground_after_s, self.calls = clock, fresh_after_s, on_ground_after_s, 0

    def state(self):
        self.calls += 1
        fresh = self.clock.t - 50.0 >= self.fresh_after_s
        on_ground = None if self.on_ground_after_s is None else self.clock.t - 50.0 >= self.on_ground_after_s
        return SimpleNamespace(time_s=self.clock.t if fresh else 49.0, on_ground=on_ground)


def test_it_waits_for_the_first_position_after_disarming():
    clock = FakeClock()
    run = SimpleNamespace(link=Link(clock, fresh_after_s=0.3))
    SwarmRunner._wait_position_after(SimpleNamespace(clock=clock), run, 50.0)
    assert 0.3 <= clock.t - 50.0 < 0.4


def test_without_one_it_gives_up_after_its_bound():
    clock = FakeClock()
    run = SimpleNamespace(link=Link(clock, fresh_after_s=1e9))
    SwarmRunner._wait_position_after(SimpleNamespace(clock=clock), run, 50.0)
    assert POSITION_AFTER_S <= clock.t - 50.0 < POSITION_AFTER_S + 0.1


def test_where_the_autopilot_reports_landed_state_it_waits_for_on_ground():
    """EXTENDED_SYS_STATE comes at 1 Hz: the disarm can come before its on-ground."""
    clock = FakeClock()
    run = SimpleNamespace(link=Link(clock, fresh_after_s=0.1, on_ground_after_s=0.8))
    SwarmRunner._wait_position_after(SimpleNamespace(clock=clock), run, 50.0)
    assert 0.8 <= clock.t - 50.0 < 0.9

import numpy as np
import pytest
from pydantic import ValidationError

from gasswarm.autopilots.link_faults import LinkFaults, FaultyLink


def make(**faults):
    out, into = [], []
    link = FaultyLink(LinkFaults(**faults), np.random.default_rng(0), out.append, lambda m, now: into.append(m))
    return link, out, into


def test_no_faults_passes_everything_at_once_in_order():
    link, out, into = make()
    for i in range(5):
        link.send(bytes([i]), 1.0)
        link.receive(i, 1.0)
    link.flush(1.0)
    assert out == [bytes([i]) for i in range(5)] and into == list(range(5))


def test_loss_rate_matches_the_setting():
    link, out, _ = make(loss_pct=20.0)
    for i in range(10_000):
        link.send(b"x", 0.0)
    link.flush(0.0)
    assert len(out) == pytest.approx(8_000, abs=150) and link.stats["lost"] == 10_000 - len(out)


def test_latency_holds_each_message_and_jitter_keeps_the_order():
    link, out, _ = make(latency_ms=200.0, jitter_ms=100.0)
    for i in range(50):
        link.send(i, i * 0.01)
    link.flush(0.199)
    assert out == []
    link.flush(10.0)
    assert out == list(range(50))


def test_duplication_and_reordering():
    link, out, _ = make(duplicate_pct=100.0)
    link.send(1, 0.0)
    link.flush(0.0)
    assert out == [1, 1] and link.stats["duplicated"] == 1
    link, out, _ = make(reorder_pct=100.0)
    link.send(1, 0.0)  # held back ...
    link.send(2, 0.0)  # ... and goes out right behind this one
    link.flush(0.0)
    assert out[:2] == [2, 1]


def test_a_held_message_is_not_held_forever():
    link, out, _ = make(reorder_pct=100.0)
    link.send(1, 0.0)
    link.flush(0.1)
    assert out == []
    link.flush(0.6)
    assert out == [1]


def test_link_drop_passes_nothing_either_way_until_it_ends():
    link, out, into = make()
    link.down_until_s = 5.0
    link.send(1, 1.0)
    link.receive(1, 4.9)
    link.send(2, 5.0)
    link.receive(2, 5.1)
    link.flush(6.0)
    assert out == [2] and into == [2] and link.stats["dropped_link"] == 2


def test_fault_settings_are_validated_by_name():
    with pytest.raises(ValidationError, match="loss_pct"):
        LinkFaults(loss_pct=150)
    with pytest.raises(ValidationError, match="unknown command 'FLY_ME'"):
        LinkFaults(deny_commands=["FLY_ME"])
    assert LinkFaults(deny_commands=["COMPONENT_ARM_DISARM"]).denied_ids() == {400}
    assert LinkFaults(vehicles=[2]).hits(2) and not LinkFaults(vehicles=[2]).hits(1) and LinkFaults().hits(7)

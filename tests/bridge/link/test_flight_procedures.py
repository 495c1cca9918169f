"""What a flight procedure takes as its command done when the ACK is lost: only what the
vehicle's own messages show from the moment it was sent (flight_procedures.py)."""

from gasswarm.mavlink.flavours import ARDUPILOT
from tests.bridge.link.helpers import GUIDED, M, feed, heartbeat, link_hearing

LAND = ARDUPILOT.modes["LAND"]


def attitude(tx):
    return tx.attitude_encode(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def arrivals(link, clock, gap_s: float, n: int = 4, msg=attitude) -> None:
    for _ in range(n):
        clock.t += gap_s
        feed(link, 1, msg)


def test_a_mode_counts_only_from_a_heartbeat_heard_after_the_command():
    link, clock = link_hearing()
    feed(link, 1, heartbeat(True, LAND))  # already in LAND: the last word of a link that may be gone
    in_land = link._in_mode("LAND")
    assert not in_land()
    clock.t += 1.0
    feed(link, 1, heartbeat(True, GUIDED))
    assert not in_land()
    clock.t += 1.0
    feed(link, 1, heartbeat(True, LAND))
    assert in_land()


def test_a_stream_counts_at_the_rate_asked_only():
    link, clock = link_hearing()
    asked = link._streaming_at(M.MAVLINK_MSG_ID_ATTITUDE, 0.2)
    arrivals(link, clock, 0.05)  # a default 4x faster: not what was asked
    assert not asked()
    asked = link._streaming_at(M.MAVLINK_MSG_ID_ATTITUDE, 0.2)
    arrivals(link, clock, 1.0)  # 5x slower
    assert not asked()
    asked = link._streaming_at(M.MAVLINK_MSG_ID_ATTITUDE, 0.2)
    arrivals(link, clock, 0.2, n=3)
    assert not asked()  # three since it was asked: not yet enough to tell
    arrivals(link, clock, 0.0, n=1)  # a duplicate: one gap of three
    assert asked()
    assert not link._streaming_at(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 0.1)()  # another stream, never heard


def test_a_take_off_counts_once_in_the_air_or_half_way_up():
    link, _ = link_hearing()
    feed(link, 1, heartbeat(True))
    climbing = link._taking_off(20.0)
    link._on_ground, link._alt_rel_m = True, 0.3
    assert not climbing()  # armed, on the ground, its altitude noise
    link._alt_rel_m = 12.0
    assert not climbing()  # its land detector says on the ground, whatever the altitude reads
    link._on_ground = False  # the autopilot's land detector: in the air
    assert climbing()
    link._on_ground, link._alt_rel_m = None, 10.0  # no land detector heard: half way up
    assert climbing()
    link._armed = False
    assert not climbing()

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


def test_a_take_off_counts_once_in_the_air_or_half_way_up_past_the_ground_s_noise():
    link, _ = link_hearing()
    feed(link, 1, heartbeat(True))
    climbing = link._taking_off(20.0)
    link._on_ground, link._alt_rel_m = True, 1.6
    assert not climbing()  # armed, on the ground, its altitude noise (PX4 SIH's)
    assert not link._taking_off(3.0)()  # half of 3 m is inside that noise: 2.5 m up at least
    link._on_ground = False  # the autopilot's land detector: in the air
    assert climbing()
    link._on_ground, link._alt_rel_m = True, 10.0  # half way up: the land detector's word a second old
    assert climbing()
    link._armed = False
    assert not climbing()


def _waiting(link, shown, what):
    """_wait_shown on a thread of its own: what it raised, or None, once it returns."""
    import threading

    out: list = []

    def wait():
        try:
            link._wait_shown(shown, what, lambda: f"mode {link.mode}")
            out.append(None)
        except Exception as e:  # noqa: BLE001 - the test looks at it
            out.append(e)
    thread = threading.Thread(target=wait, daemon=True)
    thread.start()
    return thread, out


def test_an_accepted_mode_the_heartbeats_disagree_with_is_not_waited_for_long():
    """Three HEARTBEATs in another mode (a pilot's, a failsafe's) end the wait at once, where
    none heard it may last the command's retries."""
    from gasswarm.bridge.link.flight_procedures import HEARTBEATS_TO_DISAGREE
    from gasswarm.bridge.link.vehicle_link import LinkTimeout

    link, clock = link_hearing()
    thread, out = _waiting(link, lambda: link.mode == "LAND", "mode LAND in HEARTBEAT")
    thread.join(0.3)
    assert thread.is_alive()  # nothing heard: still waiting
    for _ in range(HEARTBEATS_TO_DISAGREE):
        feed(link, 1, heartbeat(True, GUIDED))
    thread.join(2.0)
    assert not thread.is_alive() and isinstance(out[0], LinkTimeout) and "say mode GUIDED" in str(out[0])
    thread, out = _waiting(link, lambda: link.mode == "LAND", "mode LAND in HEARTBEAT")
    feed(link, 1, heartbeat(True, LAND))
    thread.join(2.0)
    assert not thread.is_alive() and out == [None]


def _asking(link, clock, call, answer, beats):
    """`call` on a thread of its own while the vehicle's clock runs: each command it sends is
    answered by `answer(command)` (an ACK's frame, or None: lost), then `beats` HEARTBEATs come.
    Returns what it raised (or None) and the commands it sent."""
    import threading
    import time

    sent, out = [], []

    def record(command, params, confirmation=0):
        sent.append(command)
    link._send_command = record

    def run():
        try:
            call()
            out.append(None)
        except Exception as e:  # noqa: BLE001 - the test looks at it
            out.append(e)
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    answered, beats, ticks = 0, list(beats), 0
    deadline = time.monotonic() + 30.0
    while thread.is_alive() and time.monotonic() < deadline:
        while answered < len(sent):
            frame = answer(sent[answered])
            answered += 1
            if frame is not None:
                feed(link, 1, frame)
        ticks += 1
        if beats and ticks % 20 == 0:  # 1 Hz, as an autopilot sends them
            feed(link, 1, beats.pop(0))
        clock.t += 0.05
        time.sleep(0.005)
    assert not thread.is_alive()
    return out[0], sent


def _ack(result):
    return lambda command: (lambda tx: tx.command_ack_encode(command, result))


def _lost(command):
    return None


def test_a_pilot_s_mode_while_the_bridge_asks_for_its_own_is_theirs_and_not_asked_again():
    """ArduCopter asked for LAND, the ACK lost, and a HEARTBEAT in LOITER (a pilot's): no more
    attempts (each could take it back from the pilot), a TakenOver for the runner to hand over."""
    from gasswarm.bridge.link.vehicle_link import TakenOver

    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, heartbeat(True, GUIDED))
    loiter = ARDUPILOT.modes["LOITER"]
    # the ACK lost; the pilot's LOITER in the HEARTBEAT that comes instead, before the retry
    raised, sent = _asking(link, clock, lambda: link.set_mode("LAND"), lambda c: heartbeat(True, loiter), [])
    assert isinstance(raised, TakenOver) and raised.outcome == "mode_changed" and raised.mode == "LOITER", raised
    assert sent == [M.MAV_CMD_DO_SET_MODE]  # not the eight attempts a lost ACK gets


def test_a_vehicle_already_in_a_pilot_s_mode_is_not_asked_at_all():
    """Armed in LOITER (a pilot took it before the bridge's failure path asked for LAND): no
    command, TakenOver; disarmed on the ground, any mode is the bridge's to change."""
    from gasswarm.bridge.link.vehicle_link import TakenOver

    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, heartbeat(True, ARDUPILOT.modes["LOITER"]))
    raised, sent = _asking(link, clock, lambda: link.land(wait=False), _ack(M.MAV_RESULT_ACCEPTED), [])
    assert isinstance(raised, TakenOver) and raised.mode == "LOITER" and sent == [], (raised, sent)
    feed(link, 1, heartbeat(False, ARDUPILOT.modes["STABILIZE"]))  # ArduCopter's boot mode, on the ground
    raised, sent = _asking(link, clock, lambda: link.set_mode("GUIDED"), _ack(M.MAV_RESULT_ACCEPTED),
                           [heartbeat(False, GUIDED)])
    assert raised is None and sent == [M.MAV_CMD_DO_SET_MODE]


def px4_heartbeat(mode, armed=True):
    from gasswarm.mavlink.flavours import PX4

    return heartbeat(armed, PX4.modes[mode], autopilot=M.MAV_AUTOPILOT_PX4)


def test_px4_s_hold_during_land_or_rtl_is_its_own_a_posctl_a_pilot_s():
    """PX4's LAND and RTL are commands: a HOLD meanwhile may be its offboard-loss failsafe (a link
    bad enough to lose the ACK loses setpoints too), so the bridge goes on asking, and does not
    leave a vehicle nobody commands; a POSCTL is a pilot's and ends the retries. RTL at home
    showing LAND is the RTL's."""
    from gasswarm.bridge.link.vehicle_link import LinkTimeout, TakenOver

    for call in ("land", "return_to_launch"):
        for shown, expected, sends in (("HOLD", LinkTimeout, 8), ("POSCTL", TakenOver, 1)):
            link, clock = link_hearing(ack_timeout_s=0.2)
            feed(link, 1, px4_heartbeat("OFFBOARD"))
            fn = (lambda: link.land(wait=False)) if call == "land" else link.return_to_launch
            raised, sent = _asking(link, clock, fn, lambda c: px4_heartbeat(shown), [])
            assert type(raised) is expected and len(sent) == sends, (call, shown, raised, sent)
    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, px4_heartbeat("OFFBOARD"))
    raised, sent = _asking(link, clock, link.return_to_launch, lambda c: px4_heartbeat("LAND"), [])
    assert raised is None and len(sent) == 1  # its ACK lost, shown done by the LAND at home


def test_a_disarmed_vehicle_s_mode_is_no_pilot_s():
    """A reboot in the air (disarmed, in its boot mode) is the bridge's failure, not a hand-over."""
    from gasswarm.bridge.link.vehicle_link import LinkTimeout

    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, heartbeat(True, GUIDED))
    raised, sent = _asking(link, clock, lambda: link.set_mode("LAND"),
                           lambda c: heartbeat(False, ARDUPILOT.modes["STABILIZE"]), [])
    assert type(raised) is LinkTimeout and len(sent) == 8, (raised, sent)


def test_a_bridge_started_over_a_failsafe_landing_does_not_take_it_back():
    """Armed in LAND (its autopilot's failsafe): GUIDED is not asked for."""
    from gasswarm.bridge.link.vehicle_link import TakenOver

    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, heartbeat(True, LAND))
    raised, sent = _asking(link, clock, lambda: link.set_mode("GUIDED"), _ack(M.MAV_RESULT_ACCEPTED), [])
    assert isinstance(raised, TakenOver) and raised.outcome == "autopilot_failsafe" and sent == []


def test_a_pilot_s_mode_during_the_climb_is_theirs():
    from gasswarm.bridge.link.vehicle_link import TakenOver

    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, heartbeat(True, GUIDED))
    raised, sent = _asking(link, clock, lambda: link.takeoff(5.0), _ack(M.MAV_RESULT_ACCEPTED),
                           [heartbeat(True, GUIDED), heartbeat(True, ARDUPILOT.modes["LOITER"])])
    assert isinstance(raised, TakenOver) and raised.mode == "LOITER" and "take-off" in str(raised), raised
    assert sent == [M.MAV_CMD_NAV_TAKEOFF]


def test_a_pilot_s_mode_during_the_landing_is_theirs_at_once():
    """LAND accepted, then the pilot's LOITER (a landing aborted): wait_disarmed does not wait its
    60 s for a disarm that will not come, to hand the vehicle to the safe state's LAND."""
    from gasswarm.bridge.link.vehicle_link import TakenOver

    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, heartbeat(True, LAND))
    raised, _ = _asking(link, clock, link.wait_disarmed, _lost, [heartbeat(True, LAND), heartbeat(True, ARDUPILOT.modes["LOITER"])])
    assert isinstance(raised, TakenOver) and raised.mode == "LOITER", raised
    feed(link, 1, heartbeat(True, LAND))
    raised, _ = _asking(link, clock, link.wait_disarmed, _lost, [heartbeat(True, LAND), heartbeat(False, LAND)])
    assert raised is None  # landed and disarmed
    feed(link, 1, heartbeat(True, ARDUPILOT.modes["LOITER"]))  # the pilot's already: not waited for at all
    raised, _ = _asking(link, clock, link.wait_disarmed, _lost, [])
    assert isinstance(raised, TakenOver) and raised.mode == "LOITER", raised


def test_px4_s_hold_once_its_landing_shows_is_a_pilot_s():
    """PX4: a HOLD before its LAND shows may be its offboard-loss failsafe (the bridge lands it);
    once LAND has shown, the bridge no longer streams and PX4 does not go to HOLD by itself: a
    HOLD then is a GCS's, stopping the descent, and the wait ends at once."""
    from gasswarm.bridge.link.vehicle_link import TakenOver

    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, px4_heartbeat("OFFBOARD"))
    raised, _ = _asking(link, clock, link.wait_disarmed, _lost,
                        [px4_heartbeat("HOLD"), px4_heartbeat("LAND"), px4_heartbeat("LAND", armed=False)])
    assert raised is None  # an old HOLD, then its LAND, then down
    feed(link, 1, px4_heartbeat("LAND"))
    raised, _ = _asking(link, clock, link.wait_disarmed, _lost, [px4_heartbeat("LAND"), px4_heartbeat("HOLD")])
    assert isinstance(raised, TakenOver) and raised.mode == "HOLD", raised


def test_an_accepted_mode_that_becomes_another_s_is_a_hand_over_and_one_not_taken_a_failure():
    from gasswarm.bridge.link.vehicle_link import LinkTimeout, TakenOver

    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, heartbeat(True, GUIDED))
    rtl = ARDUPILOT.modes["RTL"]  # its own failsafe's RTL
    raised, _ = _asking(link, clock, lambda: link.set_mode("LAND"), _ack(M.MAV_RESULT_ACCEPTED),
                        [heartbeat(True, rtl)] * 3)
    assert isinstance(raised, TakenOver) and raised.outcome == "autopilot_failsafe", raised
    # accepted, but the vehicle stays in the mode it was in: the bridge's failure, not a hand-over
    feed(link, 1, heartbeat(True, GUIDED))
    raised, _ = _asking(link, clock, lambda: link.set_mode("LAND"), _ack(M.MAV_RESULT_ACCEPTED),
                        [heartbeat(True, GUIDED)] * 3)
    assert type(raised) is LinkTimeout, raised


def test_px4_s_own_hold_while_entering_offboard_is_not_taken_for_a_pilot():
    """PX4 goes to HOLD by itself after a take-off and on an offboard loss: a HOLD shown while
    OFFBOARD is asked stays a failure (the runner's safe state), a POSCTL is a pilot's."""
    from gasswarm.bridge.link.vehicle_link import LinkTimeout, TakenOver
    from gasswarm.mavlink.flavours import PX4

    for shown, expected in (("HOLD", LinkTimeout), ("POSCTL", TakenOver)):
        link, clock = link_hearing(ack_timeout_s=0.2)
        feed(link, 1, px4_heartbeat("TAKEOFF"))
        assert link.flavour is PX4
        raised, _ = _asking(link, clock, lambda: link.set_mode("OFFBOARD"), _ack(M.MAV_RESULT_ACCEPTED),
                            [px4_heartbeat(shown)] * 3)
        assert type(raised) is expected, (shown, raised)
    # TAKEOFF, its ACK lost and its own HOLD shown, then OFFBOARD: entered, not handed over
    link, clock = link_hearing(ack_timeout_s=0.2)
    feed(link, 1, px4_heartbeat("TAKEOFF"))
    shown = iter(["HOLD", "OFFBOARD"])
    raised, sent = _asking(link, clock, lambda: link.set_mode("OFFBOARD"), lambda c: px4_heartbeat(next(shown)), [])
    assert raised is None and len(sent) == 2, (raised, sent)

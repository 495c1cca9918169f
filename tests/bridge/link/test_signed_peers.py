"""One bridge per drone, signed: the peers' telemetry arrives through the router signed with each
peer's own key, and the link checks each sender against its own (issue 23, finding 4)."""

from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.settings import LinkSettings, PeerPolicy
from gasswarm.mavlink.dialect import enable_signing, mavlink, signing_key
from tests.bridge.link.helpers import HOME, FakeClock, heartbeat, position

M = mavlink
KEYS = {1: signing_key(passphrase="alpha key"), 2: signing_key(passphrase="bravo key")}


def signed_link(peer_keys) -> tuple[MavlinkVehicle, list[str]]:
    logs = []
    settings = LinkSettings(signing_key=KEYS[1], peers=PeerPolicy(frozenset({2}), peer_keys))
    return MavlinkVehicle("alpha", "udpin:127.0.0.1:0", 1, HOME, FakeClock(), settings, log=logs.append), logs


def feed_signed(link, sysid: int, key, msg_fn) -> None:
    tx, rx = M.MAVLink(None, srcSystem=sysid, srcComponent=1), M.MAVLink(None)
    if key is not None:
        enable_signing(tx, key)
    for parsed in rx.parse_buffer(msg_fn(tx).pack(tx)) or ():
        link._on_message(parsed)


def test_a_peer_signed_with_its_own_key_is_heard_when_the_config_gives_that_key():
    """Before: keys were per vehicle, so the other drones' signed telemetry was rejected:
    `peers heard: {}`, `bad_signature: 2`, and no log line."""
    link, _ = signed_link({2: KEYS[2]})
    feed_signed(link, 2, KEYS[2], heartbeat(armed=True))
    feed_signed(link, 2, KEYS[2], position(0.0, 1.0))
    assert set(link.peers()) == {2}
    feed_signed(link, 1, KEYS[1], heartbeat(armed=True))  # its own vehicle, its own key
    assert link.counters.messages == 1


def test_a_peer_whose_key_is_wrong_or_unsigned_is_refused_and_said_so():
    link, logs = signed_link({2: signing_key(passphrase="not bravo's key")})
    feed_signed(link, 2, KEYS[2], heartbeat(armed=True))
    feed_signed(link, 2, KEYS[2], position(0.0, 1.0))
    feed_signed(link, 2, None, heartbeat(armed=True))
    feed_signed(link, 1, None, position(0.0, 5.0))  # its own vehicle, unsigned: not its own
    assert link.peers() == {} and link.state() is None
    assert link.counters.bad_signature == 2 and link.counters.unsigned_rejected == 2
    said = [m for m in logs if "refusing frames" in m]
    assert len(said) == 3, said  # once per sender and reason (a minute apart at most)
    assert any("peer sysid 2" in m and "another key" in m for m in said)


def test_an_unsigned_vehicle_s_link_still_checks_the_peers_whose_keys_it_has():
    """Mixed signing: alpha unsigned, bravo signed. alpha's bridge has bravo's key, so a spoofed
    unsigned bravo must not be heard."""
    settings = LinkSettings(peers=PeerPolicy(frozenset({2}), {2: KEYS[2]}))
    link = MavlinkVehicle("alpha", "udpin:127.0.0.1:0", 1, HOME, FakeClock(), settings, log=lambda m: None)
    feed_signed(link, 2, None, heartbeat(armed=True))
    feed_signed(link, 2, None, position(0.0, 1.0))
    assert link.peers() == {} and link.counters.unsigned_rejected == 2
    feed_signed(link, 2, KEYS[2], heartbeat(armed=True))
    feed_signed(link, 2, KEYS[2], position(0.0, 1.0))
    feed_signed(link, 1, None, heartbeat(armed=True))  # its own, unsigned: taken (it has no key)
    assert set(link.peers()) == {2} and link.counters.messages == 1

"""GcsRelay over real loopback sockets: a vehicle's telemetry to the GCSs the config names, a
GCS's command to the vehicle it addresses, if it may (issue 23, findings 1 and 2)."""

import socket
import time

import pytest

from gasswarm.bridge.gcs.relay import GcsRelay, RelaySettings
from gasswarm.bridge.link.vehicle_link import LinkError
from gasswarm.mavlink.dialect import enable_signing, mavlink, signing_key
from gasswarm.mavlink.flavours import ARDUPILOT

M = mavlink
GCS_KEY = signing_key(passphrase="ground station key")


class Door:
    """A vehicle's link as the relay sees it: what it was asked to send, under whose ids."""

    flavour = ARDUPILOT

    def __init__(self):
        self.got: list[tuple[str, int, int]] = []

    def send_as(self, msg, src_system, src_component):
        self.got.append((msg.get_type(), src_system, src_component))
        return b""


def udp(host="127.0.0.1"):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, 0))
    s.settimeout(0.3)
    return s


def wait_until(pred, timeout_s=5.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def encoder(sysid=250, compid=190, key=None):
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        enable_signing(mav, key)
    return mav


def frame(mav, build) -> bytes:
    return bytes(build(mav).pack(mav))


def relay_with(logs=None, **kw):
    kw.setdefault("swarm_sysids", frozenset({1, 2}))
    relay = GcsRelay(RelaySettings(**kw), log=(logs.append if logs is not None else lambda m: None))
    doors = {1: Door(), 2: Door()}
    relay.open()
    for sysid, door in doors.items():
        relay.attach(sysid, door)
    return relay, doors


def vehicle_message(sysid=1):
    mav, rx = encoder(sysid, 1), M.MAVLink(None)
    (msg,) = rx.parse_buffer(frame(mav, lambda m: m.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 4)))
    return msg


ATTACKS = [  # the review's inputs (relay1.py), as a GCS at an allowed address would send them
    lambda m: m.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0),  # force disarm
    lambda m: m.command_long_encode(1, 1, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, 0, 0, 0, 0, 0, 0),
    lambda m: m.param_set_encode(1, 0, b"FENCE_ENABLE", 0, M.MAV_PARAM_TYPE_INT8),
    lambda m: m.mission_count_encode(2, 1, 5, 0),
    lambda m: m.set_position_target_local_ned_encode(0, 2, 1, 1, 0x0DC7, 0, 0, 0, 50.0, 0, 0, 0, 0, 0, 0, 0),
    lambda m: m.manual_control_encode(1, 1000, 0, 0, 0, 0),
    lambda m: m.gps_input_encode(0, 0, 0, 0, 0, 3, -353632610, 1491652300, 584, 1, 1, 0, 0, 0, 0, 0, 0, 0, 10),
    lambda m: m.command_long_encode(0, 0, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0),  # to every vehicle
]


def test_an_allowed_gcs_sees_the_telemetry_and_takes_a_vehicle_with_a_mode_change_only():
    gcs = udp()
    relay, doors = relay_with(outputs=(f"udpin:127.0.0.1:{(port := free_port())}",), allow_from=("127.0.0.1",))
    try:
        mav = encoder()
        gcs.sendto(frame(mav, lambda m: m.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4)),
                   ("127.0.0.1", port))
        assert wait_until(lambda: relay.stats()["clients"] != {f"udpin:127.0.0.1:{port}": 0})
        relay.from_vehicle(vehicle_message())
        data, _ = gcs.recvfrom(4096)  # the telemetry, to the admitted GCS
        assert M.MAVLink(None).parse_buffer(data)[0].get_srcSystem() == 1
        for build in ATTACKS:
            gcs.sendto(frame(mav, build), ("127.0.0.1", port))
        gcs.sendto(frame(mav, lambda m: m.command_long_encode(2, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0)),
                   ("127.0.0.1", port))
        gcs.sendto(frame(mav, lambda m: m.command_long_encode(1, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)),
                   ("127.0.0.1", port))
        assert wait_until(lambda: relay.to_vehicles == 2)
        time.sleep(0.2)
        assert doors[2].got == [("COMMAND_LONG", 250, 190)] and doors[1].got == [("COMMAND_LONG", 250, 190)]
        refused = relay.stats()["refused"]
        assert refused == {"message_type": 5, "setpoint": 2, "broadcast": 1}, refused
    finally:
        relay.close()
        gcs.close()


def test_only_a_plain_change_to_a_takeover_mode_passes_and_nothing_forced():
    """ArduPilot takes SET_MODE base_mode 128 (custom mode 1) as its safety switch: the motors
    stop. STABILIZE without a pilot drops the vehicle. A forced disarm mid-air drops it too."""
    gcs = udp()
    relay, doors = relay_with(outputs=(f"udpout:127.0.0.1:{gcs.getsockname()[1]}",), forward=("mode", "disarm"))
    try:
        relay.from_vehicle(vehicle_message())
        _, relay_addr = gcs.recvfrom(4096)
        mav = encoder()
        for build in (lambda m: m.set_mode_encode(1, 128, 1),  # the safety switch
                      lambda m: m.set_mode_encode(1, 1 | 128, 5),  # LOITER, with a flag on top
                      lambda m: m.set_mode_encode(1, 1, 0),  # STABILIZE
                      lambda m: m.command_long_encode(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 0, 0, 0, 0, 0, 0),  # STABILIZE
                      lambda m: m.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0),
                      lambda m: m.set_mode_encode(1, 1, 5),  # LOITER: passes
                      lambda m: m.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)):
            gcs.sendto(frame(mav, build), relay_addr)
        assert wait_until(lambda: relay.to_vehicles == 2 and sum(relay.stats()["refused"].values()) == 5)
        assert relay.stats()["refused"] == {"mode_not_allowed": 4, "forced": 1}
        assert doors[1].got == [("SET_MODE", 250, 190), ("COMMAND_LONG", 250, 190)]
    finally:
        relay.close()
        gcs.close()


def test_a_stranger_can_neither_command_nor_listen():
    """Finding 1: a COMMAND_LONG from 127.0.0.5 was forwarded, and the attacker (even as sysid
    255, the bridge's own) also received the telemetry."""
    attacker = udp("127.0.0.5")
    port = free_port()
    logs = []
    relay, doors = relay_with(logs, outputs=(f"udpin:127.0.0.1:{port}",), allow_from=("127.0.0.1",))
    try:
        mav = encoder(255, 190)
        for _ in range(20):
            for build in ATTACKS:
                attacker.sendto(frame(mav, build), ("127.0.0.1", port))
        assert wait_until(lambda: relay.stats()["refused"].get("not_allowed", 0) == 20 * len(ATTACKS))
        relay.from_vehicle(vehicle_message())
        with pytest.raises(socket.timeout):
            attacker.recvfrom(4096)
        assert doors[1].got == doors[2].got == [] and relay.to_vehicles == 0
        named = [m for m in logs if "127.0.0.5" in m]
        assert len(named) == 1 and "not_allowed" in named[0]  # once per sender per minute
    finally:
        relay.close()
        attacker.close()


def test_a_udpout_output_hears_only_its_own_gcs():
    """Finding 1: udpout listened on 0.0.0.0:<ephemeral>, and took commands from any address."""
    gcs = udp()
    relay, doors = relay_with(outputs=(f"udpout:127.0.0.1:{gcs.getsockname()[1]}",))
    try:
        relay.from_vehicle(vehicle_message())
        data, relay_addr = gcs.recvfrom(4096)
        assert relay_addr[0] == "127.0.0.1"  # bound towards its GCS, not 0.0.0.0
        attacker = udp("127.0.0.5")
        attacker.sendto(frame(encoder(), lambda m: m.command_long_encode(1, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)),
                        relay_addr)
        gcs.sendto(frame(encoder(), lambda m: m.command_long_encode(1, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)),
                   relay_addr)
        assert wait_until(lambda: relay.to_vehicles == 1)
        time.sleep(0.2)
        assert relay.datagrams == 1 and relay.to_vehicles == 1  # the stranger's never reached it
        attacker.close()
    finally:
        relay.close()
        gcs.close()


def test_no_gcs_may_claim_a_vehicle_s_sysid():
    gcs = udp()
    relay, doors = relay_with(outputs=(f"udpout:127.0.0.1:{gcs.getsockname()[1]}",))
    try:
        relay.from_vehicle(vehicle_message())
        _, relay_addr = gcs.recvfrom(4096)
        gcs.sendto(frame(encoder(2, 1), lambda m: m.command_long_encode(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0)),
                   relay_addr)
        assert wait_until(lambda: relay.stats()["refused"].get("spoofed_vehicle") == 1)
        assert doors[1].got == []
    finally:
        relay.close()
        gcs.close()


def test_with_signed_auth_only_frames_signed_by_the_gcs_key_pass_and_once_only():
    gcs = udp()
    port = free_port()
    relay, doors = relay_with(outputs=(f"udpin:127.0.0.1:{port}",), key=GCS_KEY)
    land = lambda m: m.command_long_encode(1, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)  # noqa: E731
    try:
        gcs.sendto(frame(encoder(), land), ("127.0.0.1", port))  # unsigned
        gcs.sendto(frame(encoder(key=signing_key(passphrase="someone else")), land), ("127.0.0.1", port))
        assert wait_until(lambda: sum(relay.stats()["refused"].values()) == 2)
        assert relay.stats()["refused"] == {"unsigned": 1, "bad_signature": 1}
        relay.from_vehicle(vehicle_message())
        with pytest.raises(socket.timeout):  # not admitted: no telemetry either
            gcs.recvfrom(4096)
        good = frame(encoder(key=GCS_KEY), land)
        gcs.sendto(good, ("127.0.0.1", port))
        assert wait_until(lambda: relay.to_vehicles == 1)
        gcs.sendto(good, ("127.0.0.1", port))  # the same frame again: a replay
        assert wait_until(lambda: relay.stats()["refused"].get("replayed") == 1)
        relay.from_vehicle(vehicle_message())
        data, _ = gcs.recvfrom(4096)  # admitted: the telemetry, signed with the GCS key
        checker = M.MAVLink(None)
        enable_signing(checker, GCS_KEY)
        (msg,) = checker.parse_buffer(data)
        assert msg.get_srcSystem() == 1 and checker.signing.goodsig_count == 1
    finally:
        relay.close()
        gcs.close()


def test_udpin_clients_are_few_rate_capped_and_expire():
    """Finding 2: 1,000 one-byte datagrams from different ports made 942 clients, each sent
    every vehicle message for ever."""
    port = free_port()
    now = [0.0]
    relay = GcsRelay(RelaySettings((f"udpin:127.0.0.1:{port}",), allow_from=("127.0.0.1",), max_clients=4,
                                   client_timeout_s=10.0, rate_hz=20.0, swarm_sysids=frozenset({1})),
                     log=lambda m: None, wall_clock=lambda: now[0])
    relay.open()
    relay.attach(1, Door())
    socks = [udp() for _ in range(300)]
    try:
        beat = frame(encoder(), lambda m: m.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4))
        for k, s in enumerate(socks):
            s.sendto(b"x", ("127.0.0.1", port))
            s.sendto(beat, ("127.0.0.1", port))
            if k % 50 == 49:  # paced: a burst beyond the socket's buffer is lost by the kernel, uncounted
                assert wait_until(lambda: relay.datagrams == 2 * (k + 1)), relay.stats()
        assert relay.stats()["clients"][f"udpin:127.0.0.1:{port}"] == 4
        refused = relay.stats()["refused"]
        # the rest: no room (clients_full), or past the strangers' cap (rate: this clock stands still)
        assert refused["clients_full"] + refused["rate"] >= 296 and refused["clients_full"] > 0
        for _ in range(100):  # one client floods: its cap holds (burst 40, then 20/s)
            socks[0].sendto(beat, ("127.0.0.1", port))
            time.sleep(0.001)
        assert wait_until(lambda: relay.datagrams == 700)
        assert relay.stats()["refused"]["rate"] - refused["rate"] >= 55
        now[0] += 11.0  # silent past client_timeout_s: dropped
        relay.from_vehicle(vehicle_message())
        assert wait_until(lambda: relay.stats()["clients"][f"udpin:127.0.0.1:{port}"] == 0)
    finally:
        relay.close()
        for s in socks:
            s.close()


def test_an_output_that_cannot_be_opened_is_named():
    taken = udp()
    try:
        relay = GcsRelay(RelaySettings((f"udpin:127.0.0.1:{taken.getsockname()[1]}",), allow_from=("127.0.0.1",)),
                         log=lambda m: None)
        with pytest.raises(LinkError, match=r"gcs.outputs 'udpin:127.0.0.1:\d+': cannot open it"):
            relay.open()
    finally:
        taken.close()


def test_signed_frames_relayed_from_elsewhere_cannot_take_an_active_gcs_s_place():
    """A signature proves the key, not the sender: the GCS's frames signed for another link
    (another link id), relayed from another address, once filled max_clients, took the
    telemetry and locked the operator out."""
    gcs, attacker = udp(), udp("127.0.0.9")
    port = free_port()
    relay, doors = relay_with(outputs=(f"udpin:127.0.0.1:{port}",), key=GCS_KEY, max_clients=4)
    beat = lambda m: m.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4)  # noqa: E731
    try:
        ours = encoder(key=GCS_KEY)
        gcs.sendto(frame(ours, beat), ("127.0.0.1", port))
        assert wait_until(lambda: relay.stats()["clients"][f"udpin:127.0.0.1:{port}"] == 1)
        elsewhere = encoder(key=GCS_KEY)  # the same GCS, its link to another bridge
        elsewhere.signing.link_id = 7
        for k in range(8):
            attacker.sendto(frame(elsewhere, beat), ("127.0.0.1", port))
        assert wait_until(lambda: relay.stats()["refused"].get("identity_in_use") == 8), relay.stats()
        relay.from_vehicle(vehicle_message())
        gcs.recvfrom(4096)  # the operator still has the telemetry
        with pytest.raises(socket.timeout):
            attacker.recvfrom(4096)
    finally:
        relay.close()
        gcs.close()
        attacker.close()


def test_with_allow_from_signed_auth_also_needs_the_address():
    attacker = udp("127.0.0.9")
    port = free_port()
    relay, doors = relay_with(outputs=(f"udpin:127.0.0.1:{port}",), key=GCS_KEY, allow_from=("127.0.0.1",))
    try:
        attacker.sendto(frame(encoder(key=GCS_KEY), lambda m: m.command_long_encode(1, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0,
                                                                                   0, 0, 0, 0)), ("127.0.0.1", port))
        assert wait_until(lambda: relay.stats()["refused"] == {"not_allowed": 1})
        assert doors[1].got == []
    finally:
        relay.close()
        attacker.close()


def test_a_flood_from_one_host_does_not_starve_a_signed_gcs_calling_in_from_another():
    """The strangers' budget was one bucket: one flooding address took every token, and a signed
    GCS trying to join was refused as `rate`. Unsigned junk now costs no budget at all, and
    signed-looking junk only its own address's share."""
    import threading

    port = free_port()
    relay, doors = relay_with(outputs=(f"udpin:127.0.0.1:{port}",), key=GCS_KEY)
    stop = threading.Event()

    def flood():
        s = udp("127.0.0.9")
        junk_signed = frame(encoder(key=signing_key(passphrase="not the key")),
                            lambda m: m.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4))
        while not stop.is_set():
            for data in (b"\xfd" + bytes(40), junk_signed):
                try:
                    s.sendto(data, ("127.0.0.1", port))
                except OSError:
                    pass
        s.close()

    flooder = threading.Thread(target=flood, daemon=True)
    flooder.start()
    gcs = udp()
    try:
        time.sleep(0.5)
        mav = encoder(key=GCS_KEY)
        for _ in range(10):  # a GCS calling in at 10 Hz during the flood
            gcs.sendto(frame(mav, lambda m: m.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4)),
                       ("127.0.0.1", port))
            time.sleep(0.1)
        assert wait_until(lambda: relay.stats()["clients"][f"udpin:127.0.0.1:{port}"] == 1), relay.stats()
    finally:
        stop.set()
        flooder.join(timeout=5)
        relay.close()
        gcs.close()
    assert relay.stats()["refused"]["rate"] > 0  # the flood did hit the cap


def test_the_rate_cap_counts_frames_not_datagrams():
    """One datagram holds about 70 commands: at one token per datagram, rate_hz 1 let 702
    commands through in 2 s."""
    gcs = udp()
    relay, doors = relay_with(outputs=(f"udpout:127.0.0.1:{gcs.getsockname()[1]}",), rate_hz=1.0)
    try:
        relay.from_vehicle(vehicle_message())
        _, relay_addr = gcs.recvfrom(4096)
        mav = encoder()
        land = b"".join(frame(mav, lambda m: m.command_long_encode(1, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0))
                        for _ in range(70))
        gcs.sendto(land, relay_addr)
        assert wait_until(lambda: relay.stats()["refused"].get("rate") == 1)
        assert relay.to_vehicles == 10  # the burst (10 frames), then the cap
    finally:
        relay.close()
        gcs.close()


def test_what_is_queued_when_the_relay_closes_still_reaches_the_gcs():
    """The HEARTBEAT that tells the bridge of a hand-over is queued for the GCS at the same
    moment; the bridge then shuts down at once: closing sends it first (a loaded run's MAVProxy
    never saw the LOITER it had asked for)."""
    gcs = udp()
    relay, doors = relay_with(outputs=(f"udpout:127.0.0.1:{gcs.getsockname()[1]}",))
    try:
        relay._loop.call(lambda: [relay.from_vehicle(vehicle_message()) for _ in range(50)])  # no flush between
    finally:
        relay.close()
    got = 0
    try:
        while True:
            gcs.recvfrom(4096)
            got += 1
    except socket.timeout:
        pass
    finally:
        gcs.close()
    assert got == 50 and relay.to_gcs == 50

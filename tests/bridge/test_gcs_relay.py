"""GcsRelay routing, over real loopback sockets: a vehicle's message to every GCS output, a
GCS's message to the vehicle it addresses (0: to all), bytes unchanged."""

import socket

import pytest

from gasswarm.bridge.gcs_relay import GcsRelay
from gasswarm.bridge.link.loop_thread import LoopThread
from gasswarm.bridge.link.vehicle_link import LinkError
from gasswarm.mavlink.dialect import mavlink

M = mavlink


class Sink:
    def __init__(self):
        self.got: list[bytes] = []

    def write_raw(self, buf: bytes) -> None:
        self.got.append(bytes(buf))


def gcs_socket():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(5.0)
    return s


def wait_until(pred, timeout_s=5.0):
    import time
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_messages_go_to_every_gcs_and_back_to_the_vehicle_addressed():
    io = LoopThread("relay-test", log=lambda m: None)
    gcs_a, gcs_b = gcs_socket(), gcs_socket()
    relay = GcsRelay([f"udpout:127.0.0.1:{g.getsockname()[1]}" for g in (gcs_a, gcs_b)], io, log=lambda m: None)
    v1, v2 = Sink(), Sink()
    try:
        relay.open()
        relay.attach(1, v1)
        relay.attach(2, v2)
        vehicle = M.MAVLink(None, srcSystem=2, srcComponent=1)
        hb = vehicle.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 4).pack(vehicle)
        relay.from_vehicle(hb)
        data_a, addr = gcs_a.recvfrom(4096)
        data_b, _ = gcs_b.recvfrom(4096)
        assert data_a == data_b == hb
        gcs = M.MAVLink(None, srcSystem=250, srcComponent=190)
        cmd = gcs.command_long_encode(2, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0).pack(gcs)
        gcs_a.sendto(cmd, addr)  # the GCS answers where the relay's messages came from
        assert wait_until(lambda: v2.got == [cmd])
        ping = gcs.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4).pack(gcs)
        gcs_a.sendto(ping, addr)  # no target: every vehicle
        assert wait_until(lambda: v1.got == [ping] and v2.got == [cmd, ping])
        other = gcs.command_long_encode(9, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0).pack(gcs)
        gcs_a.sendto(other, addr)
        assert wait_until(lambda: relay.unroutable == 1)
        # signed end to end: the relay holds no key and passes the signature on untouched
        signer = M.MAVLink(None, srcSystem=250, srcComponent=190)
        signer.WIRE_PROTOCOL_VERSION = "2.0"
        signer.signing.secret_key, signer.signing.sign_outgoing, signer.signing.timestamp = bytes(range(32)), True, 1
        signed = signer.command_long_encode(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0).pack(signer)
        assert signed[2] & M.MAVLINK_IFLAG_SIGNED
        gcs_a.sendto(signed, addr)
        assert wait_until(lambda: v1.got == [ping, signed])
        assert relay.to_vehicles == 4
    finally:
        relay.close()
        io.close()
        gcs_a.close()
        gcs_b.close()


def test_an_output_that_cannot_be_opened_is_named():
    io = LoopThread("relay-test", log=lambda m: None)
    taken = gcs_socket()
    try:
        relay = GcsRelay([f"udpin:127.0.0.1:{taken.getsockname()[1]}"], io, log=lambda m: None)
        with pytest.raises(LinkError, match=r"gcs.outputs 'udpin:127.0.0.1:\d+': cannot open it"):
            relay.open()
    finally:
        io.close()
        taken.close()

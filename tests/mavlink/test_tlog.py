"""The .tlog writer, reader and replay: MAVProxy's format, read back by pymavlink's own tools."""

import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from gasswarm.mavlink.dialect import mavutil
from gasswarm.mavlink.tlog import FLUSH_EVERY_S, TlogWriter, read_tlog, read_tlogs, replay
from tests.mavlink.helpers import encoder, FakeWall, heartbeat, position

M = mavutil.mavlink


def test_what_is_written_reads_back_with_its_times(tmp_path):
    wall, vehicle = FakeWall(), encoder(3)
    w = TlogWriter(tmp_path / "v.tlog", wall_clock=wall)
    for k in range(5):
        wall.t += 0.1
        w.write(heartbeat(vehicle, custom_mode=k))
        w.write(position(vehicle, 100 * k))
    w.close()
    msgs = list(read_tlog(tmp_path / "v.tlog"))
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "GLOBAL_POSITION_INT"] * 5
    assert [m.custom_mode for m in msgs[::2]] == [0, 1, 2, 3, 4]
    assert msgs[-1].time_boot_ms == 400 and msgs[-1].get_srcSystem() == 3
    assert msgs[0]._timestamp == pytest.approx(1_765_000_000.1, abs=1e-5)
    assert msgs[-1]._timestamp - msgs[0]._timestamp == pytest.approx(0.4, abs=1e-5)
    assert w.messages == 10


def test_pymavlinks_mavlogdump_reads_it(tmp_path):
    w = TlogWriter(tmp_path / "v.tlog")
    vehicle = encoder(2)
    for k in range(3):
        w.write(heartbeat(vehicle))
        w.write(position(vehicle, 100 * k))
    w.close()
    tool = shutil.which("mavlogdump.py", path=str(Path(sys.executable).parent)) or shutil.which("mavlogdump.py")
    assert tool, "pymavlink installs mavlogdump.py beside the interpreter"
    out = subprocess.run([sys.executable, tool, "--types", "GLOBAL_POSITION_INT", str(tmp_path / "v.tlog")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stdout.splitlines() if "GLOBAL_POSITION_INT" in ln]
    assert len(lines) == 3 and "lat : 473977420" in lines[0]


def test_it_is_flushed_within_a_second_not_only_at_close(tmp_path):
    """A bridge killed mid-flight keeps its log up to the last second."""
    wall, vehicle = FakeWall(), encoder(1)
    w = TlogWriter(tmp_path / "v.tlog", wall_clock=wall)
    w.write(heartbeat(vehicle))
    assert (tmp_path / "v.tlog").stat().st_size == 0  # buffered
    wall.t += FLUSH_EVERY_S
    w.write(heartbeat(vehicle))
    assert len(list(read_tlog(tmp_path / "v.tlog"))) == 2
    w.close()
    w.write(heartbeat(vehicle))  # after close: dropped, not an error (a late telemetry callback)
    assert w.messages == 2


def test_logs_merge_by_time(tmp_path):
    wall = FakeWall()
    a, b = TlogWriter(tmp_path / "a.tlog", wall_clock=wall), TlogWriter(tmp_path / "b.tlog", wall_clock=wall)
    for k in range(4):
        wall.t += 0.05
        (a if k % 2 == 0 else b).write(position(encoder(1 if k % 2 == 0 else 2), k))
    a.close()
    b.close()
    msgs = read_tlogs([tmp_path / "a.tlog", tmp_path / "b.tlog"])
    assert [m.time_boot_ms for m in msgs] == [0, 1, 2, 3]
    assert [m.get_srcSystem() for m in msgs] == [1, 2, 1, 2]


def listener() -> tuple[socket.socket, int]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(5.0)
    return s, s.getsockname()[1]


def test_replay_sends_the_vehicles_messages_at_their_pace_to_a_gcs(tmp_path):
    wall = FakeWall()
    w = TlogWriter(tmp_path / "v.tlog", wall_clock=wall)
    vehicle, bridge = encoder(1), encoder(255)
    for k in range(5):
        wall.t += 0.2
        w.write(position(vehicle, 200 * k))
        w.write(heartbeat(bridge))  # the bridge's own: left out
    w.close()
    sock, port = listener()
    clock, slept = FakeWall(0.0), []

    def sleep(s):
        slept.append(s)
        clock.t += s

    try:
        sent = replay([tmp_path / "v.tlog"], f"udpout:127.0.0.1:{port}", speed=4.0, skip_sysids=(255,),
                      check_s=0.0, sleep=sleep, clock=clock, log=lambda m: None)
        parser = M.MAVLink(None)
        got = [m for _ in range(sent + 1) for m in parser.parse_buffer(sock.recv(4096)) or ()]
        assert got[0].get_type() == "HEARTBEAT" and got[0].type == M.MAV_TYPE_GCS  # it announces itself first
        got = got[1:]
    finally:
        sock.close()
    assert sent == 5
    assert [m.get_type() for m in got] == ["GLOBAL_POSITION_INT"] * 5
    assert [m.time_boot_ms for m in got] == [0, 200, 400, 600, 800]
    assert {m.get_srcSystem() for m in got} == {1}
    assert slept == pytest.approx([0.05] * 4)  # 0.2 s apart in the log, at 4x


def test_replay_refuses_a_speed_that_is_not_positive(tmp_path):
    with pytest.raises(ValueError, match=r"speed 0: must be > 0"):
        replay([tmp_path / "none.tlog"], "udpout:127.0.0.1:9", speed=0)


def frame(sysid: int, compid: int, build) -> bytes:
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.WIRE_PROTOCOL_VERSION = "2.0"
    return bytes(build(mav).pack(mav))


def log_of_a_flight_with_commands(path):
    """The review's log (replay1.py): a vehicle, the bridge's setpoint, a second GCS's force
    disarm through the relay, another bridge's setpoint on the router, the shared reading."""
    w = TlogWriter(path, wall_clock=FakeWall())
    w.write(frame(1, 1, lambda m: m.heartbeat_encode(2, 3, 129, 4, 4)))
    w.write(frame(255, 190, lambda m: m.set_position_target_local_ned_encode(0, 1, 1, 1, 0x0DC7, 0, 0, 0, 3, 0, 0, 0, 0, 0, 0, 0)))
    w.write(frame(254, 190, lambda m: m.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0)))
    w.write(frame(253, 190, lambda m: m.set_position_target_local_ned_encode(0, 1, 1, 1, 0x0DC7, 0, 0, 0, 9, 0, 0, 0, 0, 0, 0, 0)))
    w.write(frame(1, 191, lambda m: m.named_value_float_encode(0, b"GAS", 80.0)))
    # vehicle inputs, unaddressed: a live vehicle of any sysid would act on them
    w.write(frame(1, 1, lambda m: m.gps_input_encode(0, 0, 0, 0, 0, 3, -353632610, 1491652300, 584, 1, 1, 0, 0, 0, 0, 0,
                                                     0, 0, 10)))
    w.write(frame(1, 1, lambda m: m.adsb_vehicle_encode(7, -353632610, 1491652300, 0, 584000, 0, 0, 0, b"X", 0, 0, 0, 0)))
    w.write(frame(1, 1, lambda m: m.vision_position_estimate_encode(0, 1, 2, 3, 0, 0, 0)))
    w.write(frame(1, 1, lambda m: m.system_time_encode(1_700_000_000_000_000, 0)))
    w.close()


def received(sock) -> list:
    parser, got = M.MAVLink(None), []
    sock.settimeout(0.5)
    try:
        while True:
            got += [(m.get_type(), m.get_srcSystem()) for m in parser.parse_buffer(sock.recv(4096)) or ()]
    except socket.timeout:
        return got


def test_replay_sends_telemetry_only_unless_asked_for_commands(tmp_path):
    """Finding 10: only sysid 255 was left out: a force-disarm COMMAND_LONG from 254 and a
    SET_POSITION_TARGET from 253 both reached --to."""
    log_of_a_flight_with_commands(tmp_path / "alpha.tlog")
    sock, port = listener()
    try:
        replay([tmp_path / "alpha.tlog"], f"udpout:127.0.0.1:{port}", speed=100.0, skip_sysids=(255,), check_s=0.0,
               log=lambda m: None)
        got = received(sock)
        assert got == [("HEARTBEAT", 254), ("HEARTBEAT", 1), ("NAMED_VALUE_FLOAT", 1)], got
        replay([tmp_path / "alpha.tlog"], f"udpout:127.0.0.1:{port}", speed=100.0, skip_sysids=(255,), check_s=0.0,
               with_commands=True, log=lambda m: None)
        kinds = [k for k, _ in received(sock)]
        assert kinds.count("SET_POSITION_TARGET_LOCAL_NED") == 2 and "COMMAND_LONG" in kinds and "GPS_INPUT" in kinds
    finally:
        sock.close()


def test_replay_refuses_an_endpoint_where_a_replayed_vehicle_is_alive(tmp_path):
    """A live vehicle 1 (or a router that hears it) answers the replay's GCS heartbeat with its
    own: a second vehicle 1 would join that network."""
    import threading

    from gasswarm.mavlink.tlog import ReplayRefused

    log_of_a_flight_with_commands(tmp_path / "alpha.tlog")
    live, port = listener()
    stop = threading.Event()

    def vehicle_1():
        live.settimeout(0.1)
        beat = frame(1, 1, lambda m: m.heartbeat_encode(2, 3, 129, 4, 4))
        while not stop.is_set():
            try:
                _, addr = live.recvfrom(4096)
            except socket.timeout:
                continue
            live.sendto(beat, addr)

    t = threading.Thread(target=vehicle_1, daemon=True)
    t.start()
    try:
        with pytest.raises(ReplayRefused, match=r"sysid 1 is alive there"):
            replay([tmp_path / "alpha.tlog"], f"udpout:127.0.0.1:{port}", speed=100.0, skip_sysids=(255,),
                   check_s=1.0, log=lambda m: None)
    finally:
        stop.set()
        t.join(timeout=5)
        live.close()

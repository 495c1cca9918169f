"""A serial link (a telemetry radio, a flight controller on USB), on a pseudo-terminal: the
bridge side is pymavlink's real serial port (pyserial); a thread on the other end plays an
ArduPilot that sends HEARTBEAT and GLOBAL_POSITION_INT and reads what the bridge sends."""

import os
import threading
import time
import tty

import numpy as np

from gasswarm.mavlink.dialect import mavlink as M
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.core.clock import ScaledClock
from gasswarm.autopilots.mock.autopilot import DEFAULT_ORIGIN


def autopilot_on(fd: int, stop: threading.Event, heard: list) -> None:
    ap = M.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = M.MAVLink(None)
    parser.robust_parsing = True
    os.set_blocking(fd, False)
    lat, lon = int(DEFAULT_ORIGIN.lat_deg * 1e7), int(DEFAULT_ORIGIN.lon_deg * 1e7)
    t0 = time.monotonic()
    while not stop.is_set():
        ms = int((time.monotonic() - t0) * 1000)
        for msg in (ap.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4, 3),
                    ap.global_position_int_encode(ms, lat, lon, int(DEFAULT_ORIGIN.alt_amsl_m * 1000), 0, 0, 0, 0, 0)):
            os.write(fd, msg.pack(ap))
        try:
            heard.extend(parser.parse_buffer(os.read(fd, 4096)) or ())
        except BlockingIOError:
            pass
        time.sleep(0.05)


def test_serial_link_connects_reads_and_streams():
    master, slave = os.openpty()
    tty.setraw(slave)  # a serial line carries bytes: no echo, no newline translation
    stop, heard = threading.Event(), []
    peer = threading.Thread(target=autopilot_on, args=(master, stop, heard), daemon=True)
    peer.start()
    link = MavlinkVehicle("radio", f"{os.ttyname(slave)},57600", 1, DEFAULT_ORIGIN, ScaledClock(1.0), log=lambda m: None)
    try:
        link.connect()
        assert link.flavour.name == "ardupilot"
        link.wait_position()
        np.testing.assert_allclose(link.state().pos_ned_m, 0.0, atol=0.05)
        time.sleep(1.2)
    finally:
        link.close()
        stop.set()
        peer.join(2)
        os.close(master)
        os.close(slave)
    kinds = [m.get_type() for m in heard if m.get_srcSystem() == 255]
    assert kinds.count("HEARTBEAT") >= 2 and "TIMESYNC" in kinds  # sent from the I/O loop
    assert link.counters.messages > 20 and link.counters.foreign == 0

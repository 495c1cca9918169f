"""What the README claims of the autopilots, checked on the real ones: the bridge dies, a GCS
takes a vehicle, the geofence, and SITL restarted under a live link."""

import math
import threading
import time

import numpy as np
import pytest

from gasswarm.bridge.outputs.flight_log import read_log
from gasswarm.mavlink.dialect import mavlink
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.runner import SwarmRunner
from gasswarm.core.clock import ScaledClock
from gasswarm.config import parse_scenario
from hil_tests.sitl.conftest import (PassiveMonitor, _frame, external, observer, sitl_config,
                                     wait_for)
from hil_tests.helpers import free_udp_port, Mavproxy

# fixed ports (SITL's 5760 + 10 i and 14540 + i; the demo's mock on the same): one at a time,
# on one pytest-xdist worker (`make test` runs two)
pytestmark = pytest.mark.xdist_group("fixed_ports")

M = mavlink


def bridge_link(flavour, swarm, k=0):
    inst = swarm.instances[k]
    link = MavlinkVehicle(inst.name, inst.connection, inst.sysid, _frame(flavour, None), ScaledClock(swarm.speedup),
                          log=lambda m: None)
    link.connect()
    return link


def stream(link, vel, seconds):
    end = link.clock.now() + seconds
    while link.clock.now() < end:
        link.command_velocity(np.array(vel))
        link.clock.sleep(0.1)


def test_ardupilot_flies_on_for_guid_timeout_then_stops_and_holds(sitl_factory):
    swarm = sitl_factory("ardupilot")
    link = bridge_link("ardupilot", swarm)
    link.prepare_flight(5.0)
    gcs = observer("ardupilot", swarm)
    try:
        stream(link, (2.0, 0.0, 0.0), 4.0)
        link.close()  # the bridge is gone: no setpoints, no heartbeats
        clock = gcs.clock
        t_dead = clock.now()
        boot_dead_s = gcs.state().boot_time_s
        clock.sleep(1.5)
        assert gcs.state().speed_h_mps > 1.5  # still flying its last setpoint (GUID_TIMEOUT 3 s)
        # 7 s of the autopilot's own time (a lockstep SITL on a loaded machine runs behind the
        # bridge's clock: it had not stopped by 7 s of that in one CI run), bounded
        while gcs.state().boot_time_s < boot_dead_s + 7.0 and clock.now() < t_dead + 28.0:
            clock.sleep(0.1)
        s = gcs.state()
        assert s.speed_h_mps < 0.3 and s.armed and gcs.mode == "GUIDED"  # stopped, holding
        assert abs(s.alt_rel_m - 5.0) < 1.0
    finally:
        gcs.close()


def test_px4_leaves_offboard_after_com_of_loss_t_for_its_failsafe(sitl_factory):
    """PX4 SIH, as shipped and with no RC: COM_OF_LOSS_T (1 s) after the last setpoint it
    leaves OFFBOARD for its offboard-loss action, which without RC falls back to Return (seen
    here: RTL straight away, no HOLD in between). The mock's PX4 models a vehicle with RC: HOLD."""
    swarm = sitl_factory("px4")
    link = bridge_link("px4", swarm)
    link.prepare_flight(5.0)
    stream(link, (1.0, 0.0, 0.0), 3.0)
    link.close()
    t_dead = time.monotonic()
    monitor = PassiveMonitor("udpin:127.0.0.1:14540", 1, "px4")  # the offboard port, sending nothing
    try:
        wait_for(lambda: monitor.mode == "RTL", 6.0, "RTL after offboard loss")
        assert time.monotonic() - t_dead > 0.6  # not before COM_OF_LOSS_T
        assert monitor.armed and monitor.modes_seen[-1] == "RTL" and "HOLD" not in monitor.modes_seen
    finally:
        monitor.close()


def fly_in_thread(cfg):
    runner = SwarmRunner(cfg, live=False, log=lambda m: None)
    out = {}
    thread = threading.Thread(target=lambda: out.update(summary=runner.run()), daemon=True)
    thread.start()
    return runner, thread, out


def wait_seeking(runner, seconds_sim: float, timeout_wall_s: float = 180.0):
    """Until the vehicle seeks (connect and take-off done): 180 s of wall time, for a PX4 SIH
    starved by a loaded machine (90 s ran out once with two busy processes beside `make test`)."""
    def seeking():
        return bool(runner.runs) and runner.runs[0].phase == "seeking"
    try:
        wait_for(seeking, timeout_wall_s, "seeking")
    except AssertionError as e:
        r = runner.runs[0] if runner.runs else None
        s = r.link.state() if r else None
        raise AssertionError(f"{e}; phase {r.phase if r else '-'}, error {r.error if r else '-'}, "
                             f"{'no position' if s is None else f'{s.alt_rel_m:.1f} m, {s.mode}'}") from None
    runner.clock.sleep(seconds_sim)


@pytest.mark.parametrize("flavour,gcs_mode", [("ardupilot", "LOITER"), ("px4", "HOLD")])
def test_a_mode_change_from_a_gcs_is_a_hand_over(sitl_factory, tmp_path, flavour, gcs_mode):
    """A pilot's or GCS's mode change ends the seek as mode_changed and is left alone; on PX4 a
    HOLD the bridge did not cause (no outage recorded) is not taken back into OFFBOARD."""
    swarm = sitl_factory(flavour)
    cfg = parse_scenario(external(sitl_config(flavour, tmp_path), swarm))
    runner, thread, out = fly_in_thread(cfg)
    wait_seeking(runner, 3.0)
    gcs = observer(flavour, swarm)
    try:
        gcs.set_mode(gcs_mode)
        thread.join(timeout=60)
        v = out["summary"]["vehicles"][0]
        assert v["outcome"] == "mode_changed" and v["error"] is None
        gcs.clock.sleep(3.0)
        assert gcs.mode == gcs_mode  # still the GCS's: the bridge sent no LAND or RTL after it
        if flavour == "px4":  # HOLD hovers. ArduCopter's LOITER follows the pilot's throttle (SITL
            # here has no RC): beside two busy processes it read disarmed by this check, which came
            # later there
            assert gcs.armed
    finally:
        gcs.close()


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_the_geofence_holds_on_a_real_autopilot(tmp_path, flavour):
    """The source lies outside the fence: the vehicle flies to the fence and stops inside it
    (PX4: its slow braking, braking_decel_mps2 0.5, is what keeps it in)."""
    data = sitl_config(flavour, tmp_path, flight={"max_flight_time_s": 25.0},
                       safety={"geofence": {"kind": "circle", "centre_ne_m": [0.0, 35.0], "radius_m": 12.0}})
    data["vehicles"] = data["vehicles"][:1]  # alpha at (-6, 35)
    summary = SwarmRunner(parse_scenario(data), live=False, log=lambda m: None).run()
    v = summary["vehicles"][0]
    assert v["outcome"] == "timeout" and not v["safety_violations"], v
    rows = read_log(summary["flight_log"])
    from_centre = [math.hypot(r["pos_n_m"], r["pos_e_m"] - 35.0) for r in rows]
    assert max(from_centre) < 12.0
    assert from_centre[-1] > 9.0  # it went as far as the fence let it (1 m stand-off)
    assert v["safety_interventions"].get("fence", 0) > 0


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_sitl_restarted_under_a_live_link(sitl_factory, tmp_path, flavour):
    """The autopilot reboots mid-seek (motors off, on the ground after a restart of SITL): the
    link comes back by itself (TCP reconnect / UDP as is), sees a disarmed vehicle and hands
    it over instead of commanding it."""
    swarm = sitl_factory(flavour)
    cfg = parse_scenario(external(sitl_config(flavour, tmp_path), swarm))
    runner, thread, out = fly_in_thread(cfg)
    wait_seeking(runner, 2.0)
    swarm.restart(0)
    thread.join(timeout=90)
    v = out["summary"]["vehicles"][0]
    assert v["outcome"] == "disarmed" and v["error"] is None, v
    assert v["link_counters"]["reboots"] >= 1 or any("reconnected" in m for m in runner.messages)


def test_mavproxy_through_the_gcs_relay_takes_an_ardupilot_vehicle(sitl_factory, tmp_path):
    """The relay on a real autopilot: MAVProxy on the bridge's GCS output sees the SITL vehicle
    and its mode change reaches it, which ends the seek as a hand-over."""
    swarm = sitl_factory("ardupilot")
    sysid = swarm.instances[0].sysid
    port = free_udp_port()
    proxy = Mavproxy(port, tmp_path)
    data = external(sitl_config("ardupilot", tmp_path), swarm)
    data["gcs"] = {"outputs": [f"udpout:127.0.0.1:{port}"]}
    runner, thread, out = fly_in_thread(parse_scenario(data))
    try:
        proxy.wait_for(f"Detected vehicle {sysid}:1")
        wait_seeking(runner, 3.0)
        proxy.send(f"vehicle {sysid}")
        proxy.send("mode LOITER")
        thread.join(timeout=60)
        assert not thread.is_alive()
        v = out["summary"]["vehicles"][0]
        assert v["outcome"] == "mode_changed" and v["error"] is None, v
        proxy.wait_for("LOITER")  # what MAVProxy then reads in the vehicle's HEARTBEAT
    finally:
        runner.abort.set()
        thread.join(timeout=30)
        proxy.close()

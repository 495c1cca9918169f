"""The turbulent puff plume flown live on the mock autopilot by the swarm method: each vehicle
shares its reading as a NAMED_VALUE_FLOAT "GAS" (logged in its .tlog as sent) and folds in what
the others share; the swarm closes in on the source."""

import threading
import time
from pathlib import Path

import yaml

from gasswarm.bridge.runner import SwarmRunner
from gasswarm.config import parse_scenario
from gasswarm.mavlink.shared_reading import COMPANION_COMPID, is_gas_reading
from gasswarm.mavlink.tlog import read_tlog
from hil_tests.conftest import free_base_port
from hil_tests.helpers import (ROOT, SPEEDUP, assert_scored_as_the_simulator, assert_round_the_walls,
                              assert_shared_for_its_seek, flight_story, fly_per_drone, free_udp_port)


LATE_DECLARATION_S = 15.0  # s of seek: a vehicle 10 m out at 1 m/s, slowed by the separation


def assert_the_others_queue_behind_the_finder(vehicles: list[dict]) -> None:
    """Once one vehicle has declared the source, the others end their seeks at their stand-offs
    behind a vehicle at the source as soon as they stand there, not at the flight time (issue
    28). (A flight in which none declares it, all three timing out, is a search that failed, not
    a queue: seen once in a loaded run, the closest 0.08 m from the source.)"""
    outcomes = sorted(v["outcome"] for v in vehicles)
    if "source_found" not in outcomes:
        assert set(outcomes) == {"timeout"}, vehicles
        return
    assert set(outcomes) <= {"source_found", "held_off", "timeout"}, vehicles
    # a timeout only after a late declaration: within LATE_DECLARATION_S of the seek's end, too
    # little time to reach a stand-off (the flight time is the same for all three)
    declared_s = min(v["time_s"] for v in vehicles if v["outcome"] == "source_found")
    assert all(v["time_s"] - declared_s <= LATE_DECLARATION_S for v in vehicles if v["outcome"] == "timeout"), vehicles
    # behind a vehicle at the source (by name; `sysid N`: a peer another bridge flies)
    ahead = {v["vehicle"] for v in vehicles}
    assert all(v["held_off_by"] in ahead - {v["vehicle"]} or v["held_off_by"].startswith("sysid ")
               for v in vehicles if v["outcome"] == "held_off"), vehicles


def test_the_swarm_shares_readings_and_closes_in_on_a_turbulent_source(tmp_path):
    data = yaml.safe_load((ROOT / "configs" / "turbulent_demo.yaml").read_text())
    data["autopilot"].update(base_port=free_base_port(3, "tcp"), speedup=5.0)
    data["output"]["dir"] = str(tmp_path)
    cfg = parse_scenario(data)
    summary = SwarmRunner(cfg, live=False, log=lambda m: None).run()
    vehicles = summary["vehicles"]
    print({v["vehicle"]: (v["outcome"], v["closest_to_source_m"], v["readings_heard"]) for v in vehicles})
    sysids = {v.name: v.sysid for v in cfg.vehicles}
    for v in vehicles:
        assert v["error"] is None, v
        assert v["landed"], v
        # every 0.5 s of its seek: the others heard it and it heard them, while they shared
        assert_shared_for_its_seek(v, vehicles, sysids, heard_frac=0.7)
        sent = [m for m in read_tlog(Path(summary["tlogs"][v["vehicle"]])) if m.get_type() == "NAMED_VALUE_FLOAT"]
        assert len(sent) >= v["readings_shared"] and all(is_gas_reading(m) for m in sent)
        assert {(m.get_srcSystem(), m.get_srcComponent()) for m in sent} == {(sysids[v["vehicle"]], COMPANION_COMPID)}
    # starts 26-30 m downwind: the swarm gets to the source (three runs: 0.20, 0.35, 0.40 m)
    assert min(v["closest_to_source_m"] for v in vehicles) < 1.5, vehicles
    assert_the_others_queue_behind_the_finder(vehicles)
    assert_scored_as_the_simulator(summary)
    # and no two vehicles met (the mock's ground truth)
    assert summary["autopilot"]["min_separation"]["distance_m"] >= cfg.safety.min_separation_m


class ForwardingRouter:
    """Every MAVLink message from one endpoint to all the others, as mavlink-router forwards a
    broadcast (MAVProxy forwards its outputs' messages to a vehicle only, so bridges behind it
    never hear each other's NAMED_VALUE_FLOATs). A test fixture, in a thread: the vehicles'
    links (`masters`) and one udpout per bridge."""

    def __init__(self, masters: list[str], outs: list[str]) -> None:
        from pymavlink import mavutil

        self.conns = [mavutil.mavlink_connection(m, source_system=250) for m in masters]
        self.conns += [mavutil.mavlink_connection(o, source_system=250) for o in outs]
        for c in self.conns:
            c.mav.robust_parsing = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=5)
        for c in self.conns:
            c.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            busy = False
            for src in self.conns:
                msg = src.recv_msg()
                while msg is not None:
                    busy = True
                    if msg.get_type() != "BAD_DATA":
                        for dst in self.conns:
                            if dst is not src:
                                dst.write(msg.get_msgbuf())
                    msg = src.recv_msg()
            if not busy:
                time.sleep(0.002)


def test_one_bridge_per_drone_hears_the_others_readings_through_a_router(mock_factory, tmp_path):
    data = yaml.safe_load((ROOT / "configs" / "turbulent_demo.yaml").read_text())
    cfg = parse_scenario(data)
    mock = mock_factory("ardupilot", vehicles=3, speedup=SPEEDUP, origin=cfg.origin.build(),
                        spawn_ne_m=[v.start_ne_m for v in cfg.vehicles], sysids=[v.sysid for v in cfg.vehicles])
    ports = [free_udp_port() for _ in cfg.vehicles]
    with ForwardingRouter([p.connection for p in mock.ports], [f"udpout:127.0.0.1:{p}" for p in ports]):
        summaries = fly_per_drone(data, None, tmp_path, SPEEDUP, ports=ports)
    vehicles = [s["vehicles"][0] for s in summaries]
    print({v["vehicle"]: (v["outcome"], v["closest_to_source_m"], v["readings_heard"]) for v in vehicles})
    sysids = {v.name: v.sysid for v in cfg.vehicles}
    for v in vehicles:
        assert v["error"] is None and v["landed"], v
        # each process shared its readings on its own link; the router carried them to the
        # others, which paired them with the positions they heard (GLOBAL_POSITION_INT)
        assert_shared_for_its_seek(v, vehicles, sysids)
    assert min(v["closest_to_source_m"] for v in vehicles) < 2.0, vehicles
    # the router carries each bridge's seek state too: the waiting two hear that the finder is there
    assert_the_others_queue_behind_the_finder(vehicles)
    assert mock.stats()["min_separation"]["distance_m"] >= cfg.safety.min_separation_m


def test_the_swarm_goes_round_the_site_s_walls_and_never_comes_near_them(tmp_path):
    """configs/turbulent_walls.yaml on the mock: the chicane of the simulator's walls setting in
    the site map, judged by assert_round_the_walls (four runs by hand at 10x: all three vehicles
    round both walls every time, the closest of each run 0.16-0.53 m from the source)."""
    data = yaml.safe_load((ROOT / "configs" / "turbulent_walls.yaml").read_text())
    data["autopilot"].update(base_port=free_base_port(3, "tcp"), speedup=SPEEDUP)
    data["output"]["dir"] = str(tmp_path)
    cfg = parse_scenario(data)
    messages: list[str] = []
    summary = SwarmRunner(cfg, live=False, log=messages.append).run()
    assert_round_the_walls(summary, cfg, flight_story(summary, messages))
    assert summary["autopilot"]["min_separation"]["distance_m"] >= cfg.safety.min_separation_m

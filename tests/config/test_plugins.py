"""Plugins in a scenario: by class path and by an installed package's entry point (the example
package, examples/plugin_controller, which `make test` installs), and every way a plugin can be
wrong, each a config error naming it."""

import json
import threading

import numpy as np

import pytest
import yaml

from gasswarm.cli import main
from gasswarm.cli.fly import one_vehicle
from gasswarm.config import ConfigError, load_scenario, parse_scenario
from gasswarm.config import controller_registry, plugins, sensor_registry
from gasswarm.controllers.plugin_guard import PluginGuard
from gasswarm.controllers.stopping import UntilStoppingRule
from gasswarm.core.sensor_frame import SensorGeometry

from tests.helpers import demo_dict

SAMPLES = "tests.plugin_samples"
RING = SensorGeometry.ring(6, 0.25)


def scenario(tmp_path, **sections):
    data = demo_dict()
    data.update(sections)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def error_of(tmp_path, **sections) -> str:
    with pytest.raises(ConfigError) as e:
        load_scenario(scenario(tmp_path, **sections))
    return str(e.value)


def test_the_example_package_registers_through_the_same_groups_as_ours():
    assert "moth_cast" in controller_registry.names() and "vector_sum" in controller_registry.names()
    assert {"serial_ascii", "simulated", "can"} <= set(sensor_registry.names())
    moth = plugins.registered("gasswarm.controllers")["moth_cast"]
    assert [(r.target, r.distribution) for r in moth] == [("gasswarm_moth.moth:MothCast", "gasswarm-moth")]
    assert plugins.registered("gasswarm.controllers")["vector_sum"][0].distribution == "gasswarm"


def test_gasswarm_plugins_lists_every_kind_and_where_it_comes_from(capsys):
    assert main(["plugins", "--json"]) == 0
    rows = {(r["group"], r["kind"]): r for r in json.loads(capsys.readouterr().out)}
    moth = rows[("gasswarm.controllers", "moth_cast")]
    assert moth["package"] == "gasswarm-moth" and moth["batched"] is False and moth["error"] is None
    assert moth["summary"].startswith("MothCast: the surge-and-cast program")
    assert rows[("gasswarm.controllers", "vector_sum")]["batched"] is True
    assert rows[("gasswarm.sensors", "serial_ascii")]["target"] == "gasswarm_moth.serial_board:SerialAsciiBoard"


def test_an_entry_point_kind_is_written_like_ours_and_checked_by_its_params(tmp_path):
    cfg = load_scenario(scenario(tmp_path, controller={"kind": "moth_cast", "threshold": 2.0,
                                                       "stopping": {"source_threshold": 230.0}}))
    ctl = cfg.controller.build(cfg.sensors.build_geometry())
    assert isinstance(ctl, UntilStoppingRule) and isinstance(ctl.inner, PluginGuard)
    assert ctl.inner.inner.threshold == 2.0 and ctl.inner.inner.speed_mps == 1.5  # its Params' default
    msg = error_of(tmp_path, controller={"kind": "moth_cast", "speed_mps": -1, "sped": 2})
    assert "controller.speed_mps: Input should be greater than 0 (got -1)" in msg
    assert "controller.sped: Extra inputs are not permitted" in msg


def test_a_class_path_plugin_flies_with_its_params_validated(tmp_path):
    cfg = load_scenario(scenario(tmp_path, controller={"kind": "plugin", "class": f"{SAMPLES}:Northward",
                                                       "params": {"speed_mps": 2.5}}))
    cmd = cfg.controller.build(RING).decide(None, None)
    assert cmd.vel_ne_mps == (2.5, 0.0)
    msg = error_of(tmp_path, controller={"kind": "plugin", "class": f"{SAMPLES}:Northward",
                                         "params": {"speed_mps": 0}})
    assert "controller.params.speed_mps: Input should be greater than 0 (got 0)" in msg


@pytest.mark.parametrize("controller, says", [
    ({"kind": "plugin", "class": "no_such_pkg.seeker:Seeker"},
     "controller.class: controller plugin class 'no_such_pkg.seeker:Seeker': cannot import 'no_such_pkg.seeker' "
     "(ModuleNotFoundError: No module named 'no_such_pkg')"),
    ({"kind": "plugin", "class": f"{SAMPLES}:Missing"}, f"module '{SAMPLES}' has no 'Missing'"),
    ({"kind": "plugin", "class": "Northward"}, "'Northward' is not a class path; write \"package.module:ClassName\""),
    ({"kind": "plugin", "class": f"{SAMPLES}:NoDecide"},
     f"controller plugin ({SAMPLES}:NoDecide): NoDecide has no decide(): a Controller needs decide"),
    ({"kind": "plugin", "class": f"{SAMPLES}:FutureApi"},
     "FutureApi is written for gasswarm plugin API 2; this gasswarm has API 1"),
    ({"kind": "plugin", "class": f"{SAMPLES}:NoParamsModel", "params": {"gian": 2}},
     "params ['gian'] do not fit NoParamsModel(geometry, gain=1.0)"),
    ({"kind": "moth-cast"}, "controller kind 'moth-cast' unknown (it is spelt moth_cast)"),
    ({"kind": "plugin"}, "controller.class: Field required"),
])
def test_a_bad_plugin_is_a_config_error_naming_it(tmp_path, controller, says):
    assert says in error_of(tmp_path, controller=controller)


def test_a_plugin_scenario_round_trips_through_one_bridge_per_drone(tmp_path):
    for controller in ({"kind": "moth_cast", "threshold": 3.0},
                       {"kind": "plugin", "class": f"{SAMPLES}:Northward", "params": {"speed_mps": 2.0}}):
        path = scenario(tmp_path, controller=controller)
        cfg = one_vehicle(load_scenario(path), "alpha", path)
        assert cfg.controller == load_scenario(path).controller and [p.name for p in cfg.peers] == ["bravo", "charlie"]


def test_a_plugin_sensor_board_by_class_path_with_per_vehicle_params(tmp_path):
    data = demo_dict()
    data["sensors"] = {"kind": "plugin", "class": f"{SAMPLES}:FixedBoard", "geometry": {"kind": "ring", "count": 4},
                       "params": {"level": 3.0}}
    data["vehicles"][0]["sensor_params"] = {"port": "/dev/ttyUSB1"}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    cfg = load_scenario(path)
    assert cfg.sensors.build_geometry().count == 4
    data["vehicles"][0]["sensor_params"] = {"prot": "/dev/ttyUSB1"}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="vehicles alpha: sensor_params: prot: Extra inputs are not permitted"):
        load_scenario(path)


@pytest.mark.parametrize("sensors, says", [
    ({"kind": "plugin", "class": f"{SAMPLES}:NotABoard"}, "NotABoard is not a gasswarm.api.SensorArray"),
    ({"kind": "plugin", "class": f"{SAMPLES}:FixedBoard", "params": {"levle": 1}}, "sensors.params.levle: Extra inputs"),
    ({"kind": "serial_ascii"}, "sensors.url: Field required"),
    ({"kind": "serial_ascii", "url": "socket://127.0.0.1:1", "baudrate": 0}, "sensors.baudrate: Input should be greater"),
    ({"kind": "i2c_board"}, "sensor kind 'i2c_board' unknown; one of: can, serial_ascii, simulated"),
])
def test_a_bad_sensor_plugin_is_a_config_error_naming_it(tmp_path, sensors, says):
    assert says in error_of(tmp_path, sensors=sensors)


def test_sensor_params_need_a_plugin_board(tmp_path):
    data = demo_dict()
    data["vehicles"][0]["sensor_params"] = {"port": "x"}
    with pytest.raises(ConfigError, match="sensor_params are for a plugin sensor board; sensors.kind is 'simulated'"):
        parse_scenario(data, "s.yaml")


def test_a_strangers_bytes_on_the_example_boards_port_never_raise_and_never_read_as_valid_garbage():
    """The example board's port is a door too: whatever arrives, a frame holds only finite
    readings as valid, and nothing raises."""
    from hypothesis import given, settings, strategies as st

    from gasswarm_moth.serial_board import SerialAsciiBoard
    from gasswarm.sensors.sensor_array import identity

    board = SerialAsciiBoard.__new__(SerialAsciiBoard)  # its parser and read(), without a port
    board.geometry, board.calibration, board.stale_s = SensorGeometry.ring(3, 0.25), identity, 1e9
    board._latest, board._wall_s, board.lines, board.bad_lines = np.full(3, np.nan), 0.0, 0, 0
    board._lock = threading.Lock()

    @settings(max_examples=300, deadline=None)
    @given(st.binary(max_size=80))
    def feed(line):
        board._parse(line)
        frame = board.read(None, 0.0)
        assert np.all(np.isfinite(frame.values[frame.valid]))

    feed()
    board._parse(b"1.5,inf,x")
    frame = board.read(None, 0.0)
    assert frame.values[0] == 1.5 and list(frame.valid) == [True, False, False]

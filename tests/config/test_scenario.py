
import pytest
import yaml

from gasswarm.cli import main
from gasswarm.config import ConfigError, load_scenario, parse_scenario
from gasswarm.controllers.source_belief import LEVEL_SIGMA

from tests.helpers import CONFIGS, demo_dict


@pytest.mark.parametrize("name", sorted(p.name for p in CONFIGS.glob("*.yaml") if not p.name.startswith(("train_", "sweep_"))))
def test_shipped_configs_load(name):
    cfg = load_scenario(CONFIGS / name)
    assert len(cfg.vehicles) >= 2
    assert cfg.controller.build(cfg.sensors.build_geometry()) is not None


def test_sitl_configs_use_the_sitl_port_numbering():
    from gasswarm.autopilots.sitl import plan_instances

    for name, flavour, conns in (("sitl_ardupilot.yaml", "ardupilot", [f"tcp:127.0.0.1:{5760 + 10 * i}" for i in range(3)]),
                                 ("sitl_px4.yaml", "px4", [f"udpin:127.0.0.1:{14540 + i}" for i in range(3)])):
        cfg = load_scenario(CONFIGS / name)
        assert cfg.autopilot.kind == "sitl" and cfg.autopilot.flavour == flavour
        plan = plan_instances(flavour, [v.name for v in cfg.vehicles], [v.sysid for v in cfg.vehicles],
                              [(0.0, 0.0, 0.0)] * len(cfg.vehicles))
        assert [i.connection for i in plan] == conns
        # the demo's starts, so SITL and mock fly the same scenario
        assert [v.start_ne_m for v in cfg.vehicles] == [v.start_ne_m for v in load_scenario(CONFIGS / "demo.yaml").vehicles]


def errors_for(mutate, tmp_path) -> str:
    data = demo_dict()
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as e:
        load_scenario(path)
    return str(e.value)


def test_error_names_file_field_value_and_allowed(tmp_path):
    msg = errors_for(lambda d: d["autopilot"].update(flavour="betaflight"), tmp_path)
    assert "bad.yaml" in msg and "autopilot.flavour" in msg and "'betaflight'" in msg
    assert "'ardupilot' or 'px4'" in msg


def test_error_for_out_of_range_number(tmp_path):
    msg = errors_for(lambda d: d["sensors"].update(noise_sigma=-1), tmp_path)
    assert "sensors.noise_sigma" in msg and "greater than or equal to 0" in msg and "(got -1)" in msg


def test_error_for_nested_list_item(tmp_path):
    msg = errors_for(lambda d: d["vehicles"][1].update(sysid=300), tmp_path)
    assert "vehicles[1].sysid" in msg and "(got 300)" in msg


def test_unknown_field_is_an_error(tmp_path):
    msg = errors_for(lambda d: d["flight"].update(altitude_ft=16), tmp_path)
    assert "flight.altitude_ft" in msg and "Extra inputs are not permitted" in msg


def test_unbalanced_geometry_is_rejected_at_load_time(tmp_path):
    def lopsided(d):
        d["sensors"]["geometry"] = {"kind": "custom", "positions_body_m": [[0.2, 0], [0, 0.2], [-0.2, 0]]}
    msg = errors_for(lopsided, tmp_path)
    assert "sensors.geometry" in msg and "allow_unbalanced_geometry" in msg

    def allowed(d):
        lopsided(d)
        d["controller"]["allow_unbalanced_geometry"] = True
    data = demo_dict()
    allowed(data)
    parse_scenario(data)


def test_external_autopilot_needs_connections(tmp_path):
    def external(d):
        d["autopilot"] = {"kind": "external"}
    msg = errors_for(external, tmp_path)
    assert "vehicles[0] (alpha): 'connection' is required" in msg


def test_duplicate_vehicle_names(tmp_path):
    msg = errors_for(lambda d: d["vehicles"][1].update(name="alpha"), tmp_path)
    assert "unique" in msg and "alpha" in msg


def test_yaml_syntax_error_gives_the_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\nplume: {kind: gaussian\n")
    with pytest.raises(ConfigError, match=r"broken.yaml: not valid YAML at line \d+"):
        load_scenario(path)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read configuration"):
        load_scenario(tmp_path / "nope.yaml")


def test_cli_prints_config_errors_without_traceback(tmp_path, capsys):
    data = demo_dict()
    data["flight"]["altitude_m"] = 500
    path = tmp_path / "high.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["fly", str(path), "--no-live"]) == 2
    err = capsys.readouterr().err
    assert "flight.altitude_m" in err and "less than or equal to 120" in err and "(got 500)" in err
    assert "Traceback" not in err


def test_source_estimator_accepts_an_unbalanced_geometry():
    data = demo_dict()
    data["sensors"]["geometry"] = {"kind": "custom", "positions_body_m": [[0.2, 0], [0, 0.2], [-0.2, 0]]}
    data["controller"] = {"kind": "source_estimator", "calibration": {"alpha": 100.0, "beta": 60.0, "gamma": 0.0}}
    cfg = parse_scenario(data)
    ctl = cfg.controller.build(cfg.sensors.build_geometry())
    assert ctl.calibration.beta == 60.0


def test_puff_plume_and_mox_dynamics_build():
    data = demo_dict()
    data["plume"] = {"kind": "puff", "warm_up_s": 20.0, "seed": 4}
    data["sensors"]["dynamics"] = {"kind": "mox"}
    cfg = parse_scenario(data)
    plume = cfg.plume.build()
    assert plume.time_s == pytest.approx(20.0) and len(plume.ages_s) > 100
    assert cfg.sensors.dynamics.build().tau_decay_s == pytest.approx(15.71)


def test_unknown_controller_kind_lists_the_choices(tmp_path):
    msg = errors_for(lambda d: d.update(controller={"kind": "magic"}), tmp_path)
    assert "controller: controller kind 'magic' unknown; one of: " in msg and "source_estimator" in msg and "kind plugin" in msg


def can_dict() -> dict:
    return yaml.safe_load((CONFIGS / "can_demo.yaml").read_text())


def test_can_config_resolves_the_dbc_next_to_the_configs(tmp_path):
    path = tmp_path / "can.yaml"
    path.write_text(yaml.safe_dump(can_dict()))  # no DBC in tmp_path: found in configs/
    cfg = load_scenario(path)
    assert cfg.sensors.dbc == str((CONFIGS / "gas_sensor_array.dbc").resolve())
    assert cfg.sensors.bus.kwargs() == {"interface": "udp_multicast", "channel": "239.74.163.2", "port": 43113}
    assert cfg.sensors.bus.kwargs(channel="can1")["channel"] == "can1"


def test_can_config_errors(tmp_path):
    data = can_dict()
    data["sensors"]["dbc"] = "missing.dbc"
    path = tmp_path / "a.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="sensors.dbc: file 'missing.dbc' not found"):
        load_scenario(path)
    data = can_dict()
    data["sensors"]["sensors"][1]["index"] = 0
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"sensor indices must be unique, got \[0, 0, 2"):
        load_scenario(path)
    data = can_dict()
    data["sensors"]["bus"] = {"channel": "can0"}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="sensors.bus.interface: Field required"):
        load_scenario(path)


@pytest.mark.parametrize("name", sorted(p.name for p in CONFIGS.glob("train_*.yaml")))
def test_shipped_training_configs_load(name):
    from gasswarm.config import load_model
    from gasswarm.rl.run import TrainArgs
    from gasswarm.rl.world import WorldConfig

    args = load_model(CONFIGS / name, TrainArgs)
    assert args.total_episodes >= 10_000 and all(isinstance(w, WorldConfig) for w in [args.world, *args.extra_worlds])


def test_a_training_world_s_bad_value_is_named(tmp_path):
    from gasswarm.config import ConfigError, load_model
    from gasswarm.rl.run import TrainArgs

    path = tmp_path / "train.yaml"
    path.write_text("world: {n_robots: 0, formation: ring}\n")
    with pytest.raises(ConfigError) as e:
        load_model(path, TrainArgs)
    assert "world.n_robots" in str(e.value) and "greater than or equal to 1" in str(e.value) and "(got 0)" in str(e.value)
    assert "world.formation" in str(e.value) and "'uniform', 'random' or 'fixed'" in str(e.value)
    path.write_text("world: {formation: fixed, sensor_angles_deg: [0, 90]}\n")
    with pytest.raises(ConfigError, match=r"world: .*fixed' needs sensor_angles_deg with n_sensors = 6 angles, got "
                                          r"\(0.0, 90.0\)"):
        load_model(path, TrainArgs)


def test_a_gcs_output_that_is_not_a_udp_connection_string_is_named(tmp_path):
    msg = errors_for(lambda d: d.update(gcs={"outputs": ["udpout:127.0.0.1:14550", "serial:/dev/ttyUSB0"]}), tmp_path)
    assert "gcs.outputs" in msg and "'serial:/dev/ttyUSB0'" in msg
    assert "udpout:HOST:PORT or udpin:HOST:PORT" in msg
    assert "port 1-65535" in errors_for(lambda d: d.update(gcs={"outputs": ["udpin:0.0.0.0:70000"]}), tmp_path)


@pytest.mark.parametrize("kind", ["surge_cast", "infotaxis", "swarm_belief"])
def test_plume_tracking_controllers_build_with_their_stopping_rule(kind):
    data = yaml.safe_load((CONFIGS / "turbulent_demo.yaml").read_text())
    data["controller"]["kind"] = kind
    if kind == "surge_cast":
        data["controller"].pop("search_area")
    cfg = parse_scenario(data)
    ctl = cfg.controller.build(cfg.sensors.build_geometry())
    assert hasattr(ctl, "hear")
    assert cfg.plume.build().meander_region_m == (-10.0, 10.0, -5.0, 35.0)


def test_a_swarm_belief_standoff_within_the_separation_kept_is_a_config_error(tmp_path):
    """Its waiting vehicles, nearer the place than the safety layer keeps vehicles apart, would
    hold the finder off it (PX4's 4 m against a 3.5 m stand-off: 56 % against 82 % found)."""
    def px4_safety(d):
        d.update(yaml.safe_load((CONFIGS / "turbulent_demo.yaml").read_text()))
        d["safety"].update(separation_buffer_m=2.0)

    msg = errors_for(px4_safety, tmp_path)
    assert "controller.standoff_m (3.5) must be at least 4.5 m" in msg
    assert "safety.min_separation_m 2 + separation_buffer_m 2" in msg and "Traceback" not in msg
    data = yaml.safe_load((CONFIGS / "turbulent_demo.yaml").read_text())
    data["safety"]["separation_buffer_m"] = 2.0
    data["controller"]["standoff_m"] = 4.5
    cfg = parse_scenario(data)
    assert cfg.controller.build(cfg.sensors.build_geometry()).standoff_m == 4.5
    assert parse_scenario(yaml.safe_load((CONFIGS / "turbulent_demo.yaml").read_text())).controller.standoff_m == 3.5
    # what the separation asks, no more: 2 m kept takes 2.5 m; 1.1 + 2.2 m kept, 3.8 m exactly
    for sep, buf, standoff in ((2.0, 0.0, 2.5), (1.1, 2.2, 3.8)):
        data["safety"].update(min_separation_m=sep, separation_buffer_m=buf)
        data["controller"]["standoff_m"] = standoff
        assert parse_scenario(data).controller.standoff_m == standoff
    data["controller"]["standoff_m"] = 3.7
    with pytest.raises(ConfigError, match=r"controller.standoff_m \(3.7\) must be at least 3.8 m"):
        parse_scenario(data)
    del data["safety"]["min_separation_m"]  # no separation layer: nothing to stand off beyond
    assert parse_scenario(data).controller.standoff_m == 3.7


def test_a_search_area_out_of_order_or_too_fine_is_named(tmp_path):
    def edit(area):
        def fn(d):
            d.update(yaml.safe_load((CONFIGS / "turbulent_demo.yaml").read_text()))
            d["controller"]["search_area"] = area
        return fn

    msg = errors_for(edit({"north_m": [10.0, -10.0]}), tmp_path)
    assert "controller.search_area" in msg and "min < max" in msg and "[10.0, -10.0]" in msg
    msg = errors_for(edit({"north_m": [-500.0, 500.0], "east_m": [-500.0, 500.0], "cell_m": 0.5}), tmp_path)
    assert "4000000 cells" in msg and "cell_m larger" in msg


def test_a_policy_of_one_fixed_formation_flies_only_that_formation(tmp_path):
    """Its state carries no sensor positions: on another layout it would steer wrong, silently."""
    import numpy as np

    from gasswarm.controllers.policy import DEFAULT_POLICY, NumpyPolicy

    angles = [0.0, 10.0, 100.0, 170.0, 250.0, 300.0]
    policy = NumpyPolicy.load(DEFAULT_POLICY)
    policy.meta["observation"] = {"ranging_beams": 0, "neighbours": 0, "formation": "fixed", "sensor_angles_deg": angles}
    policy.save(tmp_path / "fixed.npz")
    data = yaml.safe_load((CONFIGS / "policy_demo.yaml").read_text())
    data["controller"]["path"] = str(tmp_path / "fixed.npz")
    with pytest.raises(ConfigError, match=r"trained with sensors at \[0.0, 10.0, 100.0, 170.0, 250.0, 300.0\] deg .*"
                                          r"puts them at \[0.0, 60.0, 120.0, 180.0, 240.0, 300.0\] deg"):
        parse_scenario(data)
    radians = np.radians(angles)
    data["sensors"]["geometry"] = {"kind": "custom",
                                   "positions_body_m": [[0.5 * np.cos(a), 0.5 * np.sin(a)] for a in radians]}
    parse_scenario(data)


def _signed(d):
    for v in d["vehicles"]:
        v["signing"] = {"passphrase": f"the key of {v['name']}"}


def test_who_may_command_through_a_gcs_output_is_written_out(tmp_path):
    udpin = {"outputs": ["udpin:127.0.0.1:14550"]}
    msg = errors_for(lambda d: d.update(gcs=udpin), tmp_path)
    assert "gcs.allow_from: required with a udpin output on unsigned links" in msg
    assert "not an IPv4 address" in errors_for(lambda d: d.update(gcs={**udpin, "allow_from": ["anywhere"]}), tmp_path)
    assert "'telemetry'" in errors_for(lambda d: d.update(gcs={**udpin, "allow_from": ["127.0.0.1"],
                                                              "forward": ["mode", "telemetry"]}), tmp_path)
    # signed links: a GCS key, and no address auth
    msg = errors_for(lambda d: (_signed(d), d.update(gcs={"outputs": ["udpout:127.0.0.1:14550"]})), tmp_path)
    assert "gcs.signing: required with signed auth" in msg
    msg = errors_for(lambda d: (_signed(d), d.update(gcs={"outputs": ["udpout:127.0.0.1:14550"], "auth": "address"})),
                     tmp_path)
    assert "would put unsigned commands onto signed links" in msg
    data = demo_dict()
    _signed(data)
    data["gcs"] = {"outputs": ["udpin:127.0.0.1:14550"], "signing": {"passphrase": "ground station"}}
    assert parse_scenario(data).gcs.resolved_auth(links_signed=True) == "signed"


def test_a_signed_vehicle_s_peers_need_their_keys_and_their_own_sysids(tmp_path):
    msg = errors_for(lambda d: (_signed(d), d.update(peers=[{"name": "delta", "sysid": 9}])), tmp_path)
    assert "peers ['delta']: no signing key" in msg
    msg = errors_for(lambda d: d.update(peers=[{"name": "delta", "sysid": 2}]), tmp_path)
    assert "peers[0] (delta): sysid 2 is taken" in msg
    assert "repeated: ['alpha']" in errors_for(lambda d: d.update(peers=[{"name": "alpha", "sysid": 9}]), tmp_path)


def test_a_polygon_fence_that_crosses_itself_is_named(tmp_path):
    bow_tie = {"kind": "polygon", "vertices_ne_m": [[0, 0], [10, 0], [0, 10], [10, 10]]}
    msg = errors_for(lambda d: d["safety"].update(geofence=bow_tie), tmp_path)
    assert "safety.geofence" in msg and "must not cross itself" in msg and "edge 1" in msg


def test_vehicles_that_start_closer_than_min_separation_are_a_config_error_naming_both():
    data = demo_dict()
    data["vehicles"][2]["start_ne_m"] = [data["vehicles"][0]["start_ne_m"][0] + 1.5, data["vehicles"][0]["start_ne_m"][1]]
    with pytest.raises(ConfigError) as e:
        parse_scenario(data)
    assert "vehicles alpha and charlie start 1.50 m apart" in str(e.value)
    assert "closer than safety.min_separation_m 2" in str(e.value)
    data["safety"]["min_separation_m"] = 1.0  # what the scenario asks for is what is checked
    assert parse_scenario(data).vehicles[2].start_ne_m == (-4.5, 35.0)


def test_mox_deconvolution_builds_on_the_array_and_is_not_combined_with_a_decay_test(tmp_path):
    data = demo_dict()
    data["sensors"]["dynamics"] = {"kind": "mox"}
    data["sensors"]["deconvolve"] = {"window_s": 1.5}
    cfg = parse_scenario(data)
    assert cfg.sensors.deconvolve.build().window_s == 1.5

    def both(d):
        d["sensors"].update(deconvolve={}, dynamics={"kind": "mox"})
        d["controller"] = {"kind": "surge_cast", "threshold": 10.0, "mox_decay_s": 15.7}

    msg = errors_for(both, tmp_path)
    assert "controller.mox_decay_s (15.7)" in msg and "sensors.deconvolve" in msg
    assert "reading_lag_s" not in msg  # surge_cast has none to set
    msg = errors_for(lambda d: d["sensors"].update(deconvolve={"window_s": 0}, dynamics={"kind": "mox"}), tmp_path)
    assert "sensors.deconvolve.window_s" in msg
    msg = errors_for(lambda d: d["sensors"].update(deconvolve={}), tmp_path)  # nothing to invert
    assert "sensors" in msg and "no dynamics" in msg and "dynamics: {kind: mox}" in msg

    def lagged_belief(d):
        d["sensors"].update(deconvolve={"window_s": 3.0}, dynamics={"kind": "mox"})
        d["controller"] = {"kind": "swarm_belief", "threshold": 10.0, "mox_decay_s": 15.7}

    msg = errors_for(lagged_belief, tmp_path)
    assert "controller.reading_lag_s" in msg and "= 1.5 s" in msg


def test_a_can_array_does_not_both_deconvolve_and_range_by_eq2(tmp_path):
    data = can_dict()
    data["sensors"]["deconvolve"] = {}
    data["sensors"]["sensors"][1]["eq2"] = {"alpha": 100.0, "beta": 60.0, "gamma": 0.0}
    path = tmp_path / "can.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as e:
        load_scenario(path)
    assert "sensors[1].eq2" in str(e.value) and "deconvolve" in str(e.value)
    del data["sensors"]["sensors"][1]["eq2"]
    path.write_text(yaml.safe_dump(data))
    assert load_scenario(path).sensors.deconvolve.window_s == 2.0


@pytest.mark.parametrize("kind", ["infotaxis", "swarm_infotaxis", "swarm_belief"])
def test_a_belief_controllers_level_sigma_reaches_its_belief_and_null_turns_the_level_off(kind, tmp_path):
    data = yaml.safe_load((CONFIGS / "turbulent_demo.yaml").read_text())
    data["controller"]["kind"] = kind
    data["controller"].pop("standoff_m", None)
    cfg = parse_scenario(data)
    assert cfg.controller.build(cfg.sensors.build_geometry()).belief.level_sigma == LEVEL_SIGMA
    for sigma in (0.5, None):
        data["controller"]["level_sigma"] = sigma
        cfg = parse_scenario(data)
        assert cfg.controller.build(cfg.sensors.build_geometry()).belief.level_sigma == sigma

    def negative(d):
        d.update(yaml.safe_load((CONFIGS / "turbulent_demo.yaml").read_text()))
        d["controller"]["level_sigma"] = -1.0

    msg = errors_for(negative, tmp_path)
    assert "controller" in msg and "level_sigma" in msg and "-1" in msg and "Traceback" not in msg


# ------------------------------------------------------------------ the site map
def test_the_site_s_walls_reach_the_envelope_and_the_puffs(tmp_path):
    data = demo_dict()
    data["site"] = {"walls_ne_m": [[-10.0, 12.0, 2.0, 12.0]]}
    data["safety"]["wall_clearance_m"] = 1.5
    cfg = parse_scenario(data)
    limits = cfg.build_limits()
    assert limits.walls.segments_ne_m == ((-10.0, 12.0, 2.0, 12.0),) and limits.wall_clearance_m == 1.5
    from gasswarm.fields.plumes import GaussianPlume

    assert isinstance(cfg.build_plume(), GaussianPlume)  # no air goes round its walls: it builds all the same
    data["plume"] = {"kind": "puff", "warm_up_s": 5.0}
    assert parse_scenario(data).build_plume().walls_m.shape == (1, 1, 4)  # the puffs' walls: the site's
    assert parse_scenario(demo_dict()).build_limits().walls is None


@pytest.mark.parametrize("wall,field,why", [([0.0, 1.0, 2.0], "site.walls_ne_m[0][3]", "Field required"),
                                            ([1.0, 1.0, 1.0, 1.0], "site.walls_ne_m", "wall 0 .* at least 0.01 m apart"),
                                            ([0.0, 0.0, float("nan"), 1.0], "site.walls_ne_m", "wall 0 .* finite")])
def test_a_wall_that_is_no_segment_is_named(tmp_path, wall, field, why):
    import re

    msg = errors_for(lambda d: d.update(site={"walls_ne_m": [wall]}), tmp_path)
    assert field in msg and re.search(why, msg), msg


def test_a_vehicle_that_starts_inside_a_wall_s_clearance_is_a_config_error(tmp_path):
    def near(d):
        d["site"] = {"walls_ne_m": [[-20.0, 30.5, 20.0, 30.5]]}
        d["vehicles"][1]["start_ne_m"] = [0.0, 30.0]

    msg = errors_for(near, tmp_path)
    assert "vehicles[1] (bravo)" in msg and "0.50 m from site.walls_ne_m[0]" in msg and "wall_clearance_m (1 m)" in msg


def test_an_abort_s_rtl_with_walls_on_the_map_is_a_config_error(tmp_path):
    def rtl(d):
        d["site"] = {"walls_ne_m": [[-5.0, 20.0, 5.0, 20.0]]}
        d["safety"]["safe_action"] = "rtl"

    msg = errors_for(rtl, tmp_path)
    assert "safety.safe_action 'rtl' with site.walls_ne_m" in msg and "use 'land'" in msg

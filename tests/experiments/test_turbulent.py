import json

import numpy as np

from gasswarm.cli import main
from gasswarm.experiments import turbulent as tb


def test_cli_scores_every_controller_asked_and_writes_table_and_plots(tmp_path, capsys):
    code = main(["experiment", "turbulent", "--runs", "3", "--settings", "wind 1.0 m/s",
                 "--controllers", "vector_sum,surge_cast", "--out", str(tmp_path), "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert [(r["setting"], r["controller"], r["runs"]) for r in out["results"]] == [
        ("wind 1.0 m/s", "vector_sum", 3), ("wind 1.0 m/s", "surge_cast", 3)]
    for r in out["results"]:
        assert 0.0 <= r["success_rate"] <= 1.0
    assert "| wind 1.0 m/s | surge_cast |" in (tmp_path / "results.md").read_text()
    assert len(out["plots"]) == 1 and (tmp_path / out["plots"][0].split("/")[-1]).stat().st_size > 10_000


def test_cli_names_an_unknown_setting_or_controller_without_traceback(capsys):
    assert main(["experiment", "turbulent", "--settings", "hurricane"]) == 2
    err = capsys.readouterr().err
    assert "'hurricane'" in err and "wind 1.0 m/s" in err and "Traceback" not in err
    assert main(["experiment", "turbulent", "--controllers", "magic"]) == 2
    assert "'magic'" in capsys.readouterr().err
    assert main(["experiment", "turbulent", "--list"]) == 0
    assert "swarm_belief" in capsys.readouterr().out


def test_every_controller_flies_the_same_maps():
    a, wa = tb.fly(tb.BASE, "vector_sum", 3, seed=5)
    b, wb = tb.fly(tb.BASE, "surge_cast", 3, seed=5)
    np.testing.assert_array_equal(wa.sources, wb.sources)
    np.testing.assert_array_equal(wa.trajectory[0], wb.trajectory[0])


def test_the_swarm_method_finds_the_source_where_vector_sum_cannot():
    """A small sample of the experiment's default setting (docs/turbulent.md has the 50-run table)."""
    vs, _ = tb.fly(tb.BASE, "vector_sum", 12, seed=11)
    sw, _ = tb.fly(tb.BASE, "swarm_belief", 12, seed=11)
    assert vs.success_rate <= 0.2
    assert sw.success_rate >= 0.75 and sw.path_efficiency > 0.6


def test_a_run_of_one_setting_repeats_what_the_full_run_gives_for_it():
    (one,) = tb.run(settings=[tb.SETTINGS[2]], controllers=("surge_cast",), runs=3, seed=10)
    alone, _ = tb.fly(tb.SETTINGS[2], "surge_cast", 3, seed=12)  # the setting's own seed: 10 + its index
    assert (one.success_rate, one.time_to_source_s) == (alone.success_rate, alone.time_to_source_s) or \
        np.isnan(one.time_to_source_s) and np.isnan(alone.time_to_source_s)
    np.testing.assert_array_equal(one.per_run["success"], alone.per_run["success"])


def test_deconvolving_robots_count_a_hit_at_ten_times_the_inverse_s_noise_and_place_it_its_lag_back():
    mox = next(s for s in tb.SETTINGS if s.mox and s.mox_deconvolve)
    inverse = tb.TurbulentWorld.setting_deconvolver(mox)
    p = tb.controller_params("swarm_belief", mox)
    assert p["threshold"] == tb.HIT_NOISE_MULTIPLE * mox.noise_sigma * inverse.noise_gain > tb.HIT_THRESHOLD
    assert p["mox_decay_s"] is None and p["reading_lag_s"] == inverse.lag_s == mox.mox_window_s / 2
    raw = next(s for s in tb.SETTINGS if s.mox and not s.mox_deconvolve)  # the trackers told of the lag instead
    q = tb.controller_params("swarm_belief", raw)
    assert q["threshold"] == tb.HIT_THRESHOLD and q["mox_decay_s"] == raw.mox_decay_s
    assert q["reading_lag_s"] == raw.mox_rise_s / 2


def test_the_raw_mox_setting_flies_the_deconvolved_one_s_maps_run_for_run():
    mox = next(s for s in tb.SETTINGS if s.mox and s.mox_deconvolve)
    raw = next(s for s in tb.SETTINGS if s.mox and not s.mox_deconvolve)
    assert tb.map_index(raw) == tb.map_index(mox) == tb.SETTINGS.index(mox)
    a, b = (tb.TurbulentWorld(s, 4, np.random.default_rng(tb.map_index(s))) for s in (mox, raw))
    np.testing.assert_array_equal(a.sources, b.sources)
    np.testing.assert_array_equal(a.pos, b.pos)


def test_settings_whose_names_hold_a_comma_are_asked_for_by_name():
    from gasswarm.cli.experiments import setting_names

    known = {s.name for s in tb.SETTINGS}
    assert setting_names("walls (chicane),walls, no avoidance", known) == ["walls (chicane)", "walls, no avoidance"]
    assert setting_names("walls, no avoidance, wind 1.0 m/s", known) == ["walls, no avoidance", "wind 1.0 m/s"]
    assert setting_names("hurricane, walls", known) == ["hurricane", "walls"]  # unknown: named as given


def test_flown_until_declared_the_swarm_method_declares_near_the_source():
    """The bridge's way: each run until a robot declares the source (a small sample of the
    as-flown setting; docs/turbulent.md has the 50-run table), on the default setting's sources."""
    as_flown = next(s for s in tb.SETTINGS if s.name.startswith("as flown"))
    (d,) = tb.run([as_flown], ("swarm_belief",), runs=8, seed=3, until="declared")
    assert d.declared_rate >= 0.75 and d.right_rate >= 0.6, d
    assert 0.3 < d.path_efficiency <= 1.0 and 10.0 < d.time_s < as_flown.time_limit_s, d


def test_only_a_controller_that_declares_is_flown_until_declared(tmp_path, capsys):
    assert main(["experiment", "turbulent", "--until", "declared", "--controllers", "swarm_belief,surge_cast",
                 "--runs", "2", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "these do not: surge_cast" in err and "(swarm_belief of ours)" in err and "Traceback" not in err
    code = main(["experiment", "turbulent", "--until", "declared", "--controllers", "swarm_belief", "--runs", "2",
                 "--settings", "wind 2.0 m/s", "--out", str(tmp_path), "--json"])
    assert code == 0
    (row,) = json.loads(capsys.readouterr().out)["results"]
    assert row["setting"] == "wind 2.0 m/s" and 0.0 <= row["right_rate"] <= row["declared_rate"] <= 1.0
    assert "| wind 2.0 m/s | swarm_belief |" in (tmp_path / "results.md").read_text()


def test_the_settings_as_flown_fly_the_default_setting_s_sources():
    for name in ("as flown (3 m apart, 150 s)", "as flown on PX4 (4 m apart, 150 s)"):
        setting = next(s for s in tb.SETTINGS if s.name == name)
        assert tb.map_index(setting) == 0
        _, flown = tb.fly(setting, "vector_sum", 3, seed=tb.map_index(setting))
        _, base = tb.fly(tb.BASE, "vector_sum", 3, seed=0)
        np.testing.assert_array_equal(flown.sources, base.sources)
        keep = setting.min_separation_m + setting.separation_buffer_m
        start = flown.trajectory[0]
        assert min(np.linalg.norm(start[:, i] - start[:, j], axis=-1).min()
                   for i in range(3) for j in range(i)) >= keep  # they start as far apart as they keep
        # the swarm method's waiting robots beyond it, as a scenario must have them
        assert tb.build_controller("swarm_belief", setting).standoff_m == max(3.5, keep + 0.5)
    assert tb.build_controller("swarm_belief", tb.BASE).standoff_m == 3.5


def test_the_walls_as_flown_fly_the_chicane_s_maps_with_the_separation_layer():
    """The chicane as configs/turbulent_walls.yaml flies it: the same sources and walls as
    "walls (chicane)", the robots starting (and kept) 3 m apart, where the chicane's own robots
    need only not touch and jam at a wall (their moves cancelled)."""
    flown_setting = next(s for s in tb.SETTINGS if s.name == "walls, as flown (3 m apart, 150 s)")
    chicane = next(s for s in tb.SETTINGS if s.name == "walls (chicane)")
    assert tb.map_index(flown_setting) == tb.SETTINGS.index(chicane)
    assert flown_setting.obstacles and flown_setting.wall_slide and flown_setting.time_limit_s == 150.0
    _, flown = tb.fly(flown_setting, "swarm_belief", 4, seed=tb.map_index(flown_setting))
    _, base = tb.fly(chicane, "swarm_belief", 4, seed=tb.map_index(chicane))
    np.testing.assert_array_equal(flown.sources, base.sources)
    np.testing.assert_array_equal(flown.walls, base.walls)
    keep = flown_setting.min_separation_m + flown_setting.separation_buffer_m
    track = np.array(flown.trajectory)  # (T, E, R, 2)
    start = track[0]
    assert min(np.linalg.norm(start[:, i] - start[:, j], axis=-1).min() for i in range(3) for j in range(i)) >= keep
    # kept apart in flight by the separation layer's law (a push inside the gap: a little short of it)
    closest = min(np.linalg.norm(track[:, :, i] - track[:, :, j], axis=-1).min() for i in range(3) for j in range(i))
    assert closest > flown_setting.min_separation_m, closest

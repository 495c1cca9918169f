import pytest

from gasswarm.config.loader import ConfigError
from gasswarm.experiments.sweep.config import SHIPPED, load_sweep

pytest.importorskip("torch")


def _write(tmp_path, text: str):
    path = tmp_path / "sweep.yaml"
    path.write_text(text)
    return path


def test_the_shipped_sweep_loads():
    cfg, base = load_sweep(SHIPPED / "sweep_demo.yaml")
    assert cfg.method == "asha" and set(cfg.search) == {"learning_rate", "entropy_coef"}
    assert base["total_episodes"] == 3200 and base["learning_rate"] == 0.003  # the overrides, the train config


@pytest.mark.parametrize("body, message", [
    ("search: {learning_rat: {grid: [0.001]}}", "search.learning_rat: 0.001 does not make a valid training config: "
                                                "Extra inputs are not permitted"),
    ("search: {learning_rate: {grid: [-1]}}", "search.learning_rate: -1 does not make a valid training config: "
                                              "Input should be greater than 0"),
    ("search: {world.n_obstacles: {grid: [-3]}}", "search.world.n_obstacles: -3 does not make a valid training config"),
    ("search: {learning_rate: {choice: [0.001, 0.01]}}", "method grid takes grid values only; ['learning_rate'] are "
                                                        "drawn"),
    ("method: asha\nsearch: {total_episodes: {choice: [64, 128]}}", "total_episodes and batch_episodes cannot be "
                                                                    "searched with it"),
    ("search: {learning_rate: {grid: [0.001], choice: [0.1]}}", "give exactly one of grid, choice, uniform, "
                                                               "loguniform, got ['grid', 'choice']"),
    ("method: random\nsearch: {learning_rate: {loguniform: [0, 0.1]}}", "loguniform needs low > 0, got 0.0"),
    ("search: {}", "search"),
    ("method: random\nsearch: {world.n_obstacles: {uniform: [0, 20]}}", "search.world.n_obstacles: 7.63932 does not make "
                                                                        "a valid training config"),
    ("samples: 3\nsearch: {learning_rate: {grid: [0.001]}}", "samples 3 with method grid repeats the same trials"),
    ("search: {learning_rate: {grid: [0.001]}}\nevaluate: {worlds: [{n_obstacle: 3}]}",
     "evaluate.worlds[0]: {'n_obstacle': 3} is not a world"),
    ("method: bayes\nsearch: {learning_rate: {grid: [0.001]}}", "method"),
])
def test_a_bad_sweep_names_the_field_and_the_value(tmp_path, body, message):
    with pytest.raises(ConfigError) as e:
        load_sweep(_write(tmp_path, "train: train_paper.yaml\n" + body + "\n"))
    assert message in str(e.value)


def test_a_train_config_that_is_not_there_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"train: 'nope.yaml' is neither beside it nor a shipped config \(train_paper"):
        load_sweep(_write(tmp_path, "train: nope.yaml\nsearch: {learning_rate: {grid: [0.001]}}\n"))


def test_the_cli_reports_a_bad_sweep_without_a_traceback(tmp_path, capsys):
    from gasswarm.cli import main

    path = _write(tmp_path, "train: train_paper.yaml\nsearch: {learning_rate: {grid: [-1]}}\n")
    assert main(["sweep", str(path)]) == 2
    assert "gasswarm sweep: " in capsys.readouterr().err


def test_the_sweep_s_flags_are_checked_as_every_experiment_s(tmp_path, capsys):
    from gasswarm.cli import main

    path = _write(tmp_path, "train: train_paper.yaml\nsearch: {learning_rate: {grid: [0.01]}}\n")
    assert main(["sweep", str(path), "--jobs", "2", "--ray-address", "127.0.0.1:1"]) == 2
    assert "--jobs 2 with --ray-address: the cluster's CPUs decide" in capsys.readouterr().err
    assert main(["sweep", str(path), "--jobs", "0"]) == 2
    assert "--jobs must be >= 1, got 0" in capsys.readouterr().err

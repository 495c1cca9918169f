import json
import subprocess
import sys

import numpy as np
import pytest

from gasswarm.core.calibration import Eq2Calibration
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from gasswarm.controllers.policy import DEFAULT_POLICY, NumpyPolicy, PolicyController
from gasswarm.rl.world import WorldConfig, eq2_fit
from tests.helpers import state_at

torch = pytest.importorskip("torch")


def test_numpy_forward_matches_torch():
    from gasswarm.rl.policy_net import export, make_network, obs_scale

    world = WorldConfig()
    torch.manual_seed(0)
    net = make_network([16, 16], world)
    policy = export(net, world, {})
    x = np.random.default_rng(0).normal(size=(500, 7)) * [1, 1, 1, 1, 1, 3, 2]
    with torch.no_grad():
        expected = net(torch.as_tensor(x * obs_scale(world), dtype=torch.float32)).numpy()
    # float64 numpy against torch's float32 kernels: a wrong weight, bias or transposition is off
    # by O(0.1). 1e-5 failed once in CI (c2a5b30, max difference 2.5e-5 over 467 of
    # 18000 logits; it passes alone and beside the RL tests: cause not found; this CPU has
    # AMX-BF16, which torch's oneDNN kernels can use)
    np.testing.assert_allclose(policy.logits(x), expected, atol=1e-4)
    assert (policy.act(x) == expected.argmax(axis=1)).mean() > 0.999


def test_save_and_load_round_trip(tmp_path):
    from gasswarm.rl.policy_net import export, make_network

    world = WorldConfig()
    policy = export(make_network([8], world), world, {"note": "x"})
    policy.save(tmp_path / "p.npz")
    again = NumpyPolicy.load(tmp_path / "p.npz")
    x = np.random.default_rng(1).normal(size=(20, 7))
    np.testing.assert_array_equal(again.logits(x), policy.logits(x))
    assert again.meta["note"] == "x" and again.meta["n_actions"] == 36


def test_the_shipped_policy_says_how_it_was_made():
    policy = NumpyPolicy.load(DEFAULT_POLICY)
    trained = policy.meta["trained"]
    assert trained["algorithm"] == "ppo" and "seed" in trained and "command" in policy.meta
    assert policy.meta["shield"] is True and trained["config"]["world"]["shield"] is True
    hidden = trained["config"]["hidden"]
    assert [w.shape for w, _ in policy.weights] == list(zip([7, *hidden], [*hidden, 36]))


def test_shipped_policy_finds_the_source_on_open_maps():
    from gasswarm.experiments.evaluate import evaluate

    ev = evaluate("policy", WorldConfig(), episodes=200, seed=5)
    assert ev.success_rate >= 0.9


def frame_for(geometry, source, centre, yaw, cal):
    pts = geometry.positions_ned_m(np.array(centre), yaw)
    values = cal.value(np.linalg.norm(pts - source, axis=1))
    return SensorFrame(0.0, values, values, np.ones(geometry.count, bool), geometry)


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
@pytest.mark.parametrize("radius", [0.5, 0.25])
def test_policy_controller_heads_for_the_source_whatever_the_yaw_and_frame(yaw, radius):
    cal = eq2_fit()
    ctl = PolicyController(NumpyPolicy.load(DEFAULT_POLICY), cal, speed_mps=1.0)
    g = SensorGeometry.ring(6, radius)
    cosines = []
    rng = np.random.default_rng(0)
    for _ in range(50):
        centre, source = rng.uniform(5, 45, 2), rng.uniform(5, 45, 2)
        cmd = ctl.decide(frame_for(g, source, centre, yaw, cal), state_at(*centre, yaw_rad=yaw))
        to = (source - centre) / np.linalg.norm(source - centre)
        cosines.append(float(np.dot(cmd.vel_ne_mps, to)))
    # every step gains ground and most point close to the source; a policy trained with
    # obstacles does not always take the straightest of its 36 actions (seen: mean 0.80-0.85)
    assert min(cosines) > 0.1 and np.mean(cosines) > 0.7


def test_policy_controller_holds_without_all_its_sensors():
    ctl = PolicyController(NumpyPolicy.load(DEFAULT_POLICY), Eq2Calibration(), speed_mps=1.0)
    g = SensorGeometry.ring(6, 0.5)
    f = SensorFrame(0.0, np.ones(6), np.ones(6) * 500, [True] * 5 + [False], g)
    assert ctl.decide(f, state_at(0, 0)).hold


def test_train_cli_smoke(tmp_path):
    cfg = tmp_path / "t.yaml"
    cfg.write_text("seed: 3\ntotal_episodes: 64\nbatch_episodes: 32\nworld: {n_obstacles: 5}\ncheckpoint_every: 1\n")
    out = subprocess.run([sys.executable, "-m", "gasswarm", "train", str(cfg), "--out", str(tmp_path), "--json"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    run = tmp_path / summary["run_dir"].split("/")[-1]
    assert run.name.startswith("reinforce__3__")
    assert (run / "config.json").exists() and (run / "checkpoints" / "final.pt").exists()
    assert len(list((run / "checkpoints").glob("update_*.pt"))) == 2
    assert len((run / "episodic_rewards.csv").read_text().splitlines()) == 65
    assert list(run.glob("events.out.tfevents.*"))
    assert NumpyPolicy.load(run / "policy.npz").meta["trained"]["episodes"] == 64


def test_train_cli_reports_config_errors(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("total_episodes: -5\n")
    out = subprocess.run([sys.executable, "-m", "gasswarm", "train", str(cfg)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and "total_episodes" in out.stderr and "Traceback" not in out.stderr


def test_reinforce_learns_on_a_small_budget():
    """Random actions almost never reach the source in 100 steps; 3,000 episodes do."""
    from gasswarm.rl.train import TrainArgs, train
    from gasswarm.experiments.evaluate import evaluate
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        summary = train(TrainArgs(seed=2, total_episodes=3000, out_dir=tmp), progress=False)
        ev = evaluate(f"policy:{summary['policy']}", WorldConfig(), episodes=200, seed=9)
    assert ev.success_rate > 0.6


def test_masked_actions_are_never_chosen_and_none_allowed_means_stay():
    policy = NumpyPolicy.load(DEFAULT_POLICY)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(400, 7))
    mask = rng.random((400, 36)) < 0.1
    mask[:50] = False
    none = ~mask.any(axis=-1)
    for sampler in (rng, None):
        a = policy.act(obs, sampler, mask)
        assert none[:50].all() and (a[none] == 36).all()
        assert mask[np.flatnonzero(~none), a[~none]].all()


def test_ppo_learns_on_a_small_budget():
    """The same budget check as REINFORCE's: random actions almost never reach the source."""
    import tempfile

    from gasswarm.rl.train import TrainArgs, train
    from gasswarm.experiments.evaluate import evaluate

    with tempfile.TemporaryDirectory() as tmp:
        summary = train(TrainArgs(algorithm="ppo", seed=2, total_episodes=1500, out_dir=tmp), progress=False)
        assert summary["run_dir"].split("/")[-1].startswith("ppo__2__")
        ev = evaluate(f"policy:{summary['policy']}", WorldConfig(), episodes=200, seed=9)
    assert ev.success_rate > 0.8  # seen: 0.99 (REINFORCE needs 3,000 episodes for > 0.6)


def test_a_policy_with_a_scan_trains_with_the_shield_and_flies_live(tmp_path):
    """Its file records the observation and the shield; evaluate rebuilds that world; the live
    controller feeds it 'nothing in range' for the scan and the neighbours."""
    from gasswarm.rl.train import TrainArgs, train
    from gasswarm.experiments.evaluate import evaluate

    world = WorldConfig(n_robots=3, n_obstacles=5, shield=True, ranging_beams=8, neighbours=2)
    summary = train(TrainArgs(algorithm="ppo", total_episodes=64, batch_episodes=32, out_dir=str(tmp_path), world=world),
                    progress=False)
    policy = NumpyPolicy.load(summary["policy"])
    assert policy.meta["shield"] is True and policy.meta["observation"]["ranging_beams"] == 8
    assert policy.weights[0][0].shape == (7 + 8 + 4, 16)
    ev = evaluate(f"policy:{summary['policy']}", WorldConfig(n_robots=3, shield=True), episodes=10, seed=1)
    assert ev.episodes_with_collision == 0.0
    ctl = PolicyController(policy, eq2_fit(), speed_mps=1.0)
    g = SensorGeometry.ring(6, 0.5)
    cmd = ctl.decide(frame_for(g, np.array([30.0, 30.0]), (10.0, 10.0), 0.0, eq2_fit()), state_at(10.0, 10.0))
    assert not cmd.hold and abs(np.hypot(*cmd.vel_ne_mps) - 1.0) < 1e-9


@pytest.mark.parametrize("algorithm", ["reinforce", "ppo"])
def test_a_run_is_reproduced_by_its_arguments(tmp_path, algorithm):
    """The same arguments give the same weights, whatever the output directory and the
    checkpoints (the shipped policy is reproduced by its config)."""
    from gasswarm.rl.train import TrainArgs, train

    world = WorldConfig(n_robots=2, n_obstacles=5, shield=True)
    policies = []
    for k, every in ((0, 1), (1, 50)):
        args = TrainArgs(algorithm=algorithm, seed=4, total_episodes=96, batch_episodes=32, world=world,
                         extra_worlds=[WorldConfig(shield=True)], out_dir=str(tmp_path / str(k)), checkpoint_every=every)
        policies.append(NumpyPolicy.load(train(args, progress=False)["policy"]))
    for (w0, b0), (w1, b1) in zip(policies[0].weights, policies[1].weights):
        np.testing.assert_array_equal(w0, w1)
        np.testing.assert_array_equal(b0, b1)

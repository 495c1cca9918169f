"""A policy trained elsewhere: sb3-contrib's MaskablePPO on our gym env (the shield's mask from
action_masks()), at a small budget, exported to the numpy policy file and flown with
`controller: {kind: policy, path: ...}` on the mock, in a process where torch and SB3 cannot
be imported: the flying environment needs neither."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch
import yaml

from gasswarm.controllers.policy import NumpyPolicy
from gasswarm.experiments.evaluate import evaluate
from gasswarm.rl.sb3_export import export_sb3, train_maskable_ppo
from gasswarm.rl.world import WorldConfig
from hil_tests.conftest import free_base_port

ROOT = Path(__file__).resolve().parents[1]
NO_TORCH = ("import sys; sys.modules.update(torch=None, stable_baselines3=None, sb3_contrib=None); "
            "from gasswarm.cli import main; sys.exit(main(sys.argv[1:]))")


def test_a_maskable_ppo_policy_is_trained_exported_and_flown_without_torch(tmp_path):
    torch.set_num_threads(1)
    world = WorldConfig(n_obstacles=5, shield=True)
    model = train_maskable_ppo(world, episodes=30, seed=3, hidden=(16, 16), n_steps=512, batch_size=64)
    policy = export_sb3(model, world, {"episodes": 30})
    path = tmp_path / "sb3.npz"
    policy.save(path)
    loaded = NumpyPolicy.load(path)
    # the same actor: SB3's logits and ours, to float32 rounding, on observations of the world
    obs = np.random.default_rng(0).uniform(model.observation_space.low, model.observation_space.high,
                                           size=(64, world.obs_dim)).astype(np.float32)
    with torch.no_grad():
        theirs = model.policy.get_distribution(torch.as_tensor(obs)).distribution.logits.numpy()
    ours = loaded.logits(obs)
    assert np.allclose(ours - ours.max(-1, keepdims=True), theirs - theirs.max(-1, keepdims=True), atol=1e-5)
    assert loaded.meta["algorithm"] == "sb3_contrib MaskablePPO" and loaded.meta["shield"] is True
    mask_action, _ = model.predict(obs[:8], deterministic=True)
    assert (np.argmax(ours[:8], axis=-1) == mask_action).all()
    # our evaluator takes it as any exported policy (the shield on, as trained)
    ev = evaluate(f"policy:{path}", world, episodes=10, seed=0)
    assert 0.0 <= ev.success_rate <= 1.0 and ev.collisions_per_episode == 0.0

    data = yaml.safe_load((ROOT / "configs" / "policy_demo.yaml").read_text())
    data["autopilot"].update(base_port=free_base_port(1, "tcp"), speedup=5.0)
    data["vehicles"] = data["vehicles"][:1]
    data["controller"]["path"] = str(path)
    data["flight"]["max_flight_time_s"] = 15.0
    data["output"] = {"dir": str(tmp_path / "runs")}
    cfg = tmp_path / "sb3_flight.yaml"
    cfg.write_text(yaml.safe_dump(data))
    done = subprocess.run([sys.executable, "-c", NO_TORCH, "fly", str(cfg), "--json", "--no-live"],
                          capture_output=True, text=True, timeout=170)
    assert done.returncode == 0, done.stderr[-2000:]
    (v,) = json.loads(done.stdout)["vehicles"]
    assert v["error"] is None and v["path_length_m"] > 2.0, v
    rows = [json.loads(line) for line in Path(json.loads(done.stdout)["flight_log"]).read_text().splitlines()]
    assert sum(r["reason"].startswith("policy action") for r in rows) > 20

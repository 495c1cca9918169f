"""The example plugin (a decide-only controller) where experiments name a controller: evaluate,
the sensors experiment, the turbulent experiment, and the gym and PettingZoo envs."""

import json

import numpy as np

from gasswarm.cli import main
from gasswarm.experiments.controller_agent import ControllerAgent
from gasswarm.experiments.evaluate import evaluate
from gasswarm.rl.envs import GasSeekEnv, GasSwarmEnv
from gasswarm.rl.world import WorldConfig


def test_evaluate_flies_the_plugin_on_the_held_out_maps():
    ev = evaluate("moth_cast", WorldConfig(), episodes=20, seed=0)
    assert ev.success_rate >= 0.8 and ev.path_efficiency > 0.6, ev  # measured 1.0 / 0.92 on 50


def test_the_sensors_experiment_flies_the_plugin_one_robot_at_a_time(capsys, tmp_path):
    assert main(["experiment", "sensors", "--controllers", "moth_cast,vector_sum", "--counts", "10", "--episodes",
                 "10", "--out", str(tmp_path), "--json"]) == 0
    rows = {r["controller"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    assert rows["moth_cast"]["sensors"] == 10 and rows["moth_cast"]["mean_m"] < 30.0, rows  # 50 m out at the start
    assert main(["experiment", "sensors", "--controllers", "moth_cast", "--counts", "3", "--episodes", "2",
                 "--out", str(tmp_path)]) == 0
    assert "moth_cast: no decide_batch, so the simulator flies it one robot at a time" in capsys.readouterr().err


def test_the_turbulent_experiment_takes_a_plugin(capsys, tmp_path):
    assert main(["experiment", "turbulent", "--controllers", "moth_cast", "--settings", "wind 1.0 m/s", "--runs",
                 "4", "--no-plots", "--out", str(tmp_path), "--json"]) == 0
    rows = json.loads((tmp_path / "results.json").read_text())
    assert [r["controller"] for r in rows] == ["moth_cast"] and rows[0]["runs"] == 4


def test_a_plugin_acts_in_the_gym_and_pettingzoo_envs():
    env = GasSeekEnv()
    agent, reached = ControllerAgent(env, "moth_cast"), 0
    for ep in range(10):
        env.reset(seed=ep)
        for _ in range(env.cfg.max_steps):
            _, _, done, truncated, info = env.step(agent.act())
            if done or truncated:
                break
        reached += info["success"]
    assert reached >= 8  # measured 10 / 10
    swarm = GasSwarmEnv(n_robots=3)
    agents, reached = ControllerAgent(swarm, "moth_cast"), 0
    for ep in range(3):
        swarm.reset(seed=ep)
        while swarm.agents:
            _, _, _, _, infos = swarm.step(agents.act_all())
            reached += sum(i["success"] for i in infos.values())
    assert reached >= 7  # of 9; measured 15 / 15 over 5 maps


def test_the_agent_respects_the_shield():
    env = GasSeekEnv(WorldConfig(n_obstacles=20, shield=True))
    agent = ControllerAgent(env, "moth_cast")
    env.reset(seed=3)
    for _ in range(30):
        a = agent.act()
        mask = env.action_masks()
        assert a == env.cfg.n_actions or mask[a]
        env.step(a)
        if not env.world.active.any():
            break
    assert np.isfinite(env.world.path_length).all()

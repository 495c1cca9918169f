# `gasswarm train configs/train_shielded.yaml`: the run behind the shipped policy
# (gasswarm/policies/default.npz). PPO with the safety shield in the loop (rl/shield.py:
# actions that could collide are masked), the paper's Eq. 5 state, 7 x 64 x 64 x 36. Each batch
# draws one of the worlds, so one policy learns open maps, 20 obstacles, noisy sensors and a
# 30-robot crowd.
algorithm: ppo
seed: 11
total_episodes: 30000
batch_episodes: 64
learning_rate: 0.0003
gamma: 0.99
entropy_coef: 0.01
hidden: [64, 64]
world: {n_obstacles: 20, shield: true}
extra_worlds:
  - {n_obstacles: 0, shield: true}
  - {n_obstacles: 20, mu_noise: 0.4, shield: true}
  - {n_obstacles: 20, n_robots: 30, mu_noise: 0.4, shield: true}
checkpoint_every: 50
out_dir: runs
torch_threads: 1

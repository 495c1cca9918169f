# `gasswarm train configs/train_rich.yaml`: as train_shielded.yaml, with a richer observation
# than Eq. 5 (8 free distances of a scan, the 3 nearest robots' offsets). PPO with the safety shield in the loop (rl/shield.py:
# actions that could collide are masked), Eq. 5 + 8 + 6 = 21 inputs x 64 x 64 x 36. Each batch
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
world: {n_obstacles: 20, shield: true, ranging_beams: 8, neighbours: 3}
extra_worlds:
  - {n_obstacles: 0, shield: true, ranging_beams: 8, neighbours: 3}
  - {n_obstacles: 20, mu_noise: 0.4, shield: true, ranging_beams: 8, neighbours: 3}
  - {n_obstacles: 20, n_robots: 30, mu_noise: 0.4, shield: true, ranging_beams: 8, neighbours: 3}
checkpoint_every: 50
out_dir: runs
torch_threads: 1

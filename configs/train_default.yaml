# `gasswarm train configs/train_default.yaml`: the REINFORCE run behind the shipped policy
# (gasswarm/policies/default.npz). Batches draw one of the worlds at random, so one policy learns
# open maps, obstacles, noise and crowds. Network 7 x 16 x 16 x 36 (paper Sect. 4.2.1).
seed: 8
total_episodes: 80000
batch_episodes: 32
learning_rate: 0.003
gamma: 0.99
baseline: true
entropy_coef: 0.003
hidden: [16, 16]
world: {n_obstacles: 20}
extra_worlds:
  - {n_obstacles: 0}
checkpoint_every: 100
out_dir: runs
torch_threads: 1

# `gasswarm train configs/train_default.yaml`: the run behind the shipped policy
# (gasswarm/policies/default.npz). Each batch draws one of the worlds, so one policy learns open
# maps, 20 obstacles, noisy sensors and a 10-robot crowd. 7 x 64 x 64 x 36: the paper's 16 x 16
# hidden layers learned obstacle avoidance more slowly here (see README). The shipped weights
# are the checkpoint of update 2200 (70,400 episodes), chosen by success on validation maps
# (seed 77, not the evaluation's held-out maps); export any checkpoint with
# gasswarm.controllers.reinforce.policy_from_checkpoint(run_dir, checkpoint).
seed: 11
total_episodes: 100000
batch_episodes: 32
learning_rate: 0.002
gamma: 0.99
baseline: true
entropy_coef: 0.002
hidden: [64, 64]
world: {n_obstacles: 20}
extra_worlds:
  - {n_obstacles: 0}
  - {n_obstacles: 20, mu_noise: 0.4}
  - {n_obstacles: 20, n_robots: 10, mu_noise: 0.4}
checkpoint_every: 200
out_dir: runs
torch_threads: 1

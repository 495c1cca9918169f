# `gasswarm sweep configs/sweep_demo.yaml`: the paper's training setup (train_paper.yaml) with a
# smaller budget, searched over learning rate and entropy on Ray Tune, ASHA stopping weak trials.
train: train_paper.yaml
overrides: {total_episodes: 3200}
search:
  learning_rate: {loguniform: [0.0005, 0.01]}
  entropy_coef: {choice: [0.0, 0.01, 0.03]}
method: asha
samples: 8
seed: 0
asha: {grace_updates: 10, reduction_factor: 2}
evaluate: {episodes: 500}

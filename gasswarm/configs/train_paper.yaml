# The paper's budget: 10,000 episodes, one robot, open map (`bench/train_speed.py` times it).
seed: 1
total_episodes: 10000
batch_episodes: 64
learning_rate: 0.003
entropy_coef: 0.01
world: {n_obstacles: 0}

# @package _global_
# The paper's "optimized" settings: batch 256 episodes, buffer 200,000 episodes, epsilon annealed
# over 5M steps, 20M steps, lr 5e-4. 200,000 episodes of tiny-2ag are 100M transitions (~170 GB
# with the state grid), which does not fit in memory: the buffer is capped at 4M transitions
# (8,000 episodes, ~7 GB). The batch keeps the paper's 256 episodes' worth of transitions
# (128,000) only with GRU sequence replay (model=gru); with MLP agents it is 32,000 transitions,
# sampled once per 500 collected frames. For algo=qmix|vdn|iql.
algo:
  lr: 5e-4
  num_envs: 50
  frames_per_batch: 500
  batch_size: 32000
  buffer_size: 4000000
  updates_per_batch: 1
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 5000000
  target_update: hard
  target_update_interval: 200
  double_q: true
  standardise_rewards: false
train:
  total_frames: 20000000

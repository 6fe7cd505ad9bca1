# @package _global_
# QMIX on the continuous warehouse (200-step episodes), 998,400 environment steps (the paper's 1M):
# 128 warehouses, 1,280 frames per batch; with model=gru 8 updates per batch of 32 windows x 100
# steps (20 replayed steps per collected one), TD(lambda=0.8) along each window, lr 1e-3; epsilon
# 1 -> 0.05 over the first 200k steps; a collision penalty of 0.02 per blocked move. Measured
# (benchmarks/README.md, two torch threads, alone on the 2-core VM): greedy 4.62, 3.78, 3.81
# deliveries per episode on seeds 0-2 (mean 4.07) in 11.0 min a run. Before: 64 warehouses with one
# update of 64 windows per 640 frames ran at ~900 frames/s (too slow for 1M steps in 15 minutes);
# one update of 64 windows per 1,280 frames had not delivered at 330k steps; 2 updates: 1.31; 3
# updates: 2.62, 1.31; 5 updates: 2.12, 2.38, 2.88 without the penalty, 3.19, 2.50, 2.38 with it.
# The penalty (the value of one step of progress under the shaping: 0.1 x 0.2 units) breaks the
# tie between pushing into an obstacle and any other action, which a greedy policy otherwise
# resolves by pushing forever: without it the greedy robots were blocked in ~163 of 600 robot-steps,
# the epsilon-greedy ones in ~57. It changes what QMIX is trained on, not what is measured
# (deliveries).
env:
  overrides:
    collision_penalty: 0.02
algo:
  lr: 1e-3
  num_envs: 128
  frames_per_batch: 1280
  buffer_size: 1_000_000
  batch_size: 4096
  seq_len: 100
  sequences_per_update: 32
  updates_per_batch: 8
  td_lambda: 0.8
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 200_000
  target_update: hard
  target_update_interval: 40  # updates: 156 target refreshes in 6,240 updates
  double_q: true
  hypernet_shared_trunk: true
train:
  total_frames: 998_400  # 78 x 12,800 = 780 x 1,280: within the paper's 1M
  log_interval: 25_600
  eval_interval: 102_400
  eval_episodes: 32
  checkpoint_interval: 256_000
model:
  hidden: [128, 128]
  hidden_size: 64

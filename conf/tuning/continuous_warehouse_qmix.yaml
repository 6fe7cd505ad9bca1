# @package _global_
# QMIX on the continuous warehouse (200-step episodes), 998,400 environment steps (the paper's 1M):
# 128 warehouses, 1,280 frames per batch; with model=gru 3 updates per batch of 32 windows x 100
# steps (7.5 replayed steps per collected one), TD(lambda=0.8) along each window, lr 1e-3; epsilon
# 1 -> 0.05 over the first 200k steps. Measured (benchmarks/README.md): 64 warehouses with one update
# of 64 windows per 640 frames ran at ~900 frames/s (too slow for 1M steps in 15 minutes); one update
# of 64 windows per 1,280 frames (lr 5e-4, target every 40 updates) had not delivered at 330k steps;
# 2 updates of 32 windows: greedy 1.31 deliveries at 998k; 3 updates: 2.62 (8.6 and 10.5 minutes).
algo:
  lr: 1e-3
  num_envs: 128
  frames_per_batch: 1280
  buffer_size: 1_000_000
  batch_size: 4096
  seq_len: 100
  sequences_per_update: 32
  updates_per_batch: 3
  td_lambda: 0.8
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 200_000
  target_update: hard
  target_update_interval: 40  # updates: ~60 target refreshes in 2,340 updates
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

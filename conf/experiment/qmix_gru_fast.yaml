# @package _global_
# QMIX with GRU agents, sized for tiny-2ag on a 2-core CPU: 64 warehouses; one update of 128
# windows x 100 steps (12,800 replayed steps, ~26 episodes' worth, 20 per collected frame) per
# 640 collected frames; TD(lambda=0.8) targets along each window; epsilon 1 -> 0.05 over 2M
# steps; the hypernetworks' first layer shared. On tiny-2ag (seed 0, one CPU thread) the greedy
# team return was 2.28 at 5.12M frames (66 min); curves in benchmarks/README.md.
defaults:
  - override /algo: qmix
  - override /model: gru
algo:
  lr: 5e-4
  num_envs: 64
  frames_per_batch: 640
  buffer_size: 2_048_000
  seq_len: 100
  sequences_per_update: 128
  td_lambda: 0.8
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 2_000_000
  target_update: hard
  target_update_interval: 200
  double_q: true
  hypernet_shared_trunk: true
train:
  total_frames: 5_120_000
  log_interval: 64_000
  eval_interval: 256_000
  checkpoint_interval: 1_024_000

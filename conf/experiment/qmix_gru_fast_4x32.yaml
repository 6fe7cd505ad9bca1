# @package _global_
# QMIX with GRU agents as the paper study runs it (its grid's QMIX), sized for a 2-core CPU: 64
# warehouses; per 640 collected frames four updates of 32 windows x 100 steps (12,800 replayed steps,
# 20 per collected frame); TD(lambda=0.8) targets along each window; epsilon 1 -> 0.05 over 2M steps;
# the hypernetworks' first layer shared; a hard target update every 200 updates (every 50 batches,
# 32k collected steps). Plus what the paper's protocol and value decomposition gain from: the action
# mask (an epsilon-random action is never one that certainly does nothing, and the greedy argmax never
# picks one), the agents' observations concatenated as the mixer's state (EPyMARL's; 1.6x faster updates
# than the grid), and windows that start at an episode start (on 100-step episodes every window is one
# whole episode). Under the paper's protocol (100-step episodes, tiny-2ag, 4.992M steps) greedy 3.41,
# 3.59, 3.06 on seeds 0-2 (mean 3.35; qmix_gru_fast, one update of 128 windows per batch: 1.80);
# results/paper_protocol_5M and benchmarks/README.md have the curves.
# The experiments qmix_gru_fast and qmix_gru_fast_4x32_eps50k each change one thing of this one.
defaults:
  - override /algo: qmix
  - override /model: gru
env:
  action_mask: true
  state: concat
algo:
  lr: 5e-4
  num_envs: 64
  frames_per_batch: 640
  buffer_size: 2_048_000
  seq_len: 100
  sequences_per_update: 32
  updates_per_batch: 4
  td_lambda: 0.8
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 2_000_000
  target_update: hard
  target_update_interval: 200
  double_q: true
  hypernet_shared_trunk: true
  window_starts: episode
train:
  total_frames: 5_120_000
  log_interval: 64_000
  eval_interval: 256_000
  checkpoint_interval: 1_024_000

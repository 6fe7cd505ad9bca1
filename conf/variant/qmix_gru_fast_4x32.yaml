# @package _global_
# Study grid entry: variant qmix_gru_fast (QMIX with GRU agents, action mask, concatenated-observation
# mixer state, episode-aligned windows) with its replay split into four updates of 32 windows per
# collected batch instead of one of 128: the same 20 replayed steps per collected frame, four times
# the gradient steps. The hard target update stays every 32k collected steps (every 200 updates,
# 50 batches). On the paper's 100-step episodes the greedy return leaves zero about 1M steps earlier
# than with one update of 128 windows (probe, seed 0: 0.94 at 1.25M steps against 0.00);
# benchmarks/README.md has the curves.
defaults:
  - override /algo: qmix
  - override /model: gru
  - override /experiment: qmix_gru_fast
env:
  action_mask: true
  state: concat
algo:
  window_starts: episode
  updates_per_batch: 4
  sequences_per_update: 32
  target_update_interval: 200

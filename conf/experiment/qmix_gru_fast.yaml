# @package _global_
# qmix_gru_fast_4x32 (conf/experiment/qmix_gru_fast_4x32.yaml) with its replay as ONE update of 128
# windows x 100 steps per collected batch instead of four of 32 (the same 20 replayed steps per
# collected frame, a quarter of the optimizer steps; the hard target update every 200 updates is now
# every 200 batches, 128k collected steps). Outside the paper study's default grid since the 4x32 split
# learns faster: under the paper's protocol greedy 1.80 (results/paper_protocol_5M).
# Before issue 28 this name was also a preset without the action mask, the concatenated-observation
# state and episode-aligned windows; that run (greedy 2.28 at 5.12M frames on tiny-2ag's 500-step
# episodes, benchmarks/README.md) is this experiment with
#   env.action_mask=false env.state=native algo.window_starts=anywhere
defaults:
  - qmix_gru_fast_4x32
  - _self_
algo:
  updates_per_batch: 1
  sequences_per_update: 128

# @package _global_
# Study grid entry: variant qmix_gru_fast (QMIX with GRU agents, action mask, concatenated-observation
# mixer state, episode-aligned windows) with its replay split into four updates of 32 windows per
# collected batch instead of one of 128: the same 20 replayed steps per collected frame, four times
# the optimizer steps. The hard target update stays every 200 updates (the preset's), now every 50 batches
# (32k collected steps instead of 128k). Under the paper's protocol (100-step episodes, tiny-2ag,
# 4.992M steps) the greedy return leaves zero about 1M steps earlier than qmix_gru_fast's and climbs
# faster: greedy 3.41, 3.59, 3.06 on seeds 0-2 (mean 3.35; qmix_gru_fast 1.80); results/paper_protocol_5M
# and benchmarks/README.md have the curves.
defaults:
  - qmix_gru_fast  # conf/variant/qmix_gru_fast.yaml: algorithm, model, preset, mask, state, windows
  - _self_
algo:
  updates_per_batch: 4
  sequences_per_update: 32

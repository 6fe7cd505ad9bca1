# @package _global_
# The paper's "optimized" settings: paper_default's (conf/experiment/paper_default.yaml) with a batch of
# 256 episodes, a buffer of 200,000 episodes, epsilon annealed over 5M steps and 20M steps.
# 200,000 episodes of tiny-2ag are 100M transitions (~170 GB with the state grid), which does not fit
# in memory: the buffer is capped at 4M transitions (8,000 episodes, ~7 GB). The paper's batch of 256
# episodes (128,000 steps per update, per 500 collected frames) costs about 2.5 s per update on 2 CPU
# cores; the preset samples 32,000 transitions (MLP) or 320 windows of 100 steps (model=gru), 64
# episodes' worth. Set algo.batch_size=128000 / algo.sequences_per_update=1280 for the paper's exact batch.
# For algo=qmix|vdn|iql.
defaults:
  - paper_default
  - _self_
algo:
  batch_size: 32000
  sequences_per_update: 320
  buffer_size: 4000000
  eps_anneal_frames: 5000000
train:
  total_frames: 20000000

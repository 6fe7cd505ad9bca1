# @package _global_
# The paper's "optimized" settings: batch 256 episodes, buffer 200,000 episodes, epsilon annealed
# over 5M steps, 20M steps, lr 5e-4. 200,000 episodes of tiny-2ag are 100M transitions (~170 GB
# with the state grid), which does not fit in memory: the buffer is capped at 4M transitions
# (8,000 episodes, ~7 GB). The paper's batch of 256 episodes (128,000 steps per update, per 500
# collected frames) costs about 2.5 s per update on 2 CPU cores; the preset samples 32,000
# transitions (MLP) or 320 windows of 100 steps (model=gru), 64 episodes' worth. Set
# algo.batch_size=128000 / algo.sequences_per_update=1280 for the paper's exact batch.
# For algo=qmix|vdn|iql.
# The mixer's state is what EPyMARL's gymma wrapper (which the paper ran) hands it: the agents'
# observations concatenated (142 values on tiny-2ag), not the 6 x H x W grid (660), which also
# makes each update 1.6x faster with GRU agents (benchmarks/README.md).
env:
  state: concat
algo:
  lr: 5e-4
  num_envs: 50
  frames_per_batch: 500
  batch_size: 32000
  seq_len: 100
  sequences_per_update: 320
  buffer_size: 4000000
  updates_per_batch: 1
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 5000000
  target_update: hard
  target_update_interval: 200
  double_q: true
  standardise_rewards: false
  # Windows tile episodes (start at an episode start or k x seq_len after one), as EPyMARL's batches
  # of whole episodes: under the paper's protocol (100-step episodes) every window is one episode.
  window_starts: episode
train:
  total_frames: 20000000

# @package _global_
# The paper's "default" settings for value decomposition (EPyMARL's QMIX config): batch of 32
# episodes, a 5,000-episode buffer, epsilon annealed over 50k steps, 2M steps, lr 5e-4, one
# update per collected 500-step episode. Our MLP agents learn from transitions, so "episodes"
# become their transitions: 32 x 500 = 16,000 per update, 5,000 x 500 = 2.5M in the buffer
# (about 4 GB for tiny-2ag with the state grid). GRU agents (model=gru) replay the same 16,000
# steps as 160 windows of 100 steps (wider GRU batches than 32 windows of 500, same work).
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
  batch_size: 16000
  seq_len: 100
  sequences_per_update: 160
  buffer_size: 2500000
  updates_per_batch: 1
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 50000
  target_update: hard
  target_update_interval: 200
  double_q: true
  standardise_rewards: false
  # Windows tile episodes (start at an episode start or k x seq_len after one), as EPyMARL's batches
  # of whole episodes: under the paper's protocol (100-step episodes) every window is one episode.
  window_starts: episode
train:
  total_frames: 2000000

# @package _global_
# QMIX (and IQL, VDN: their tuning files extend this one) on simple_spread (25-step episodes, gamma 0.95): 8 envs, one update of 256 transitions
# per 16 collected, epsilon 1 -> 0.05 over the first 50k of 200k environment steps.
algo:
  lr: 5e-4
  gamma: 0.95
  num_envs: 8
  frames_per_batch: 64
  buffer_size: 100_000
  batch_size: 256
  updates_per_batch: 4
  warmup_frames: 1000
  eps_anneal_frames: 50_000
  target_update: hard
  target_update_interval: 200
train:
  total_frames: 200_000
  log_interval: 10_000
  eval_interval: 50_000
  eval_episodes: 100
  checkpoint_interval: 50_000
model:
  hidden: [128, 128]

# @package _global_
# MASAC on simple_spread, as the paper's validation: lr 3e-4, gamma 0.99, tau 0.005, buffer 50k,
# batch 128, learning after 1,000 steps; 30k environment steps.
algo:
  lr: 3e-4
  num_envs: 8
  frames_per_batch: 64
  buffer_size: 50_000
  batch_size: 128
  updates_per_batch: 8
  warmup_frames: 1000
  target_tau: 0.005
train:
  total_frames: 30_000
  log_interval: 3_000
  eval_interval: 10_000
  eval_episodes: 100
  checkpoint_interval: 30_000
model:
  hidden: [128, 128]
  critic_hidden: [256, 256]

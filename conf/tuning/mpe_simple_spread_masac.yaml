# @package _global_
# MASAC on simple_spread, the paper's validation budget of 30k environment steps. Tuned here (see
# benchmarks/README.md): gamma 0.95 for 25-step episodes, initial temperature 0.2 annealed towards
# half the maximum entropy, lr 1e-3, batches of 128, 16 updates per 128 collected frames, 128-wide
# critics (the paper's 256-wide ones cost 4x per update and learned no faster).
algo:
  lr: 1e-3
  gamma: 0.95
  num_envs: 16
  frames_per_batch: 128
  buffer_size: 50_000
  batch_size: 128
  updates_per_batch: 16
  warmup_frames: 1000
  target_tau: 0.005
  alpha_init: 0.2
  target_entropy_weight: 0.5
train:
  total_frames: 30_000
  log_interval: 3_000
  eval_interval: 10_000
  eval_episodes: 100
  checkpoint_interval: 30_000
model:
  hidden: [128, 128]
  critic_hidden: [128, 128]

# @package _global_
# Value decomposition on simple_spread (25-step episodes, gamma 0.95): 8 envs, 16 updates of 256 transitions
# per 64 collected (each transition replayed ~64 times), epsilon 1 -> 0.05 over the first 50k of 200k
# environment steps. Measured over 3 seeds (benchmarks/README.md): 16 updates -38.0 at 200k, 4 updates -42.2;
# 3-step targets (algo.n_steps=3) did not help (-45.1 against -40.9 on seed 0).
algo:
  lr: 5e-4
  gamma: 0.95
  num_envs: 8
  frames_per_batch: 64
  buffer_size: 100_000
  batch_size: 256
  updates_per_batch: 16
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

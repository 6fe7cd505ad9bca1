# @package _global_
# MASAC on simple_spread, the paper's validation budget of 30k environment steps. Tuned here (see
# benchmarks/README.md): critics on each agent's own observation (algo.critic=local: independent
# SAC critics; the state-conditioned critic ended at -59.5 over 3 seeds, -54.6 at best with more
# replay), 32 updates per 128 collected frames, gamma 0.95 for 25-step episodes, initial temperature
# 0.2 annealed towards half the maximum entropy, lr 1e-3, batches of 128, 128-wide critics (the
# paper's 256-wide ones cost 4x per update and learned no faster). Every replayed minibatch is
# rotated / mirrored by a random symmetry of the square (algo.symmetry_augmentation): greedy -45.0 over
# seeds 0-4 at 30k steps against -50.7 without.
algo:
  lr: 1e-3
  gamma: 0.95
  num_envs: 16
  frames_per_batch: 128
  buffer_size: 50_000
  batch_size: 128
  updates_per_batch: 32
  warmup_frames: 1000
  target_tau: 0.005
  alpha_init: 0.2
  target_entropy_weight: 0.5
  critic: local
  symmetry_augmentation: true
train:
  total_frames: 30_000
  log_interval: 3_000
  eval_interval: 10_000
  eval_episodes: 100
  checkpoint_interval: 30_000
model:
  hidden: [128, 128]
  critic_hidden: [128, 128]

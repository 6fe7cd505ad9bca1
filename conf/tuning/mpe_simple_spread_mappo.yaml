# @package _global_
# PPO on simple_spread (25-step episodes): 16 envs x 100 steps per batch, 4 epochs of 4 minibatches,
# 200k environment steps.
algo:
  lr: 3e-4
  num_envs: 16
  frames_per_batch: 1600
  epochs: 4
  minibatch_size: 400
  entropy_coef: 0.01
  gae_lambda: 0.95
  advantage_scaling: minibatch  # what the committed results (results/) were trained with
train:
  total_frames: 200_000
  log_interval: 16_000
  eval_interval: 48_000
  eval_episodes: 100
  checkpoint_interval: 48_000
model:
  hidden: [128, 128]
  critic_hidden: [128, 128]

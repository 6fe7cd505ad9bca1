# @package _global_
# A smoke run: a few thousand frames, small batches (what the tests and CI use).
algo:
  num_envs: 16
  frames_per_batch: 320
train:
  total_frames: 3200
  log_interval: 640
  eval_interval: 3200
  eval_episodes: 4
  checkpoint_interval: 3200

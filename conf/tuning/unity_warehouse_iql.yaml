# @package _global_
# A Unity scene: each copy is a Unity process, so 4 training copies (10 decisions each per batch) and
# 4 evaluation episodes; the paper's budget of 1M environment steps (200-decision episodes).
algo:
  num_envs: 4
  frames_per_batch: 40
train:
  total_frames: 1_000_000
  log_interval: 10_000
  eval_interval: 50_000
  eval_episodes: 4
  checkpoint_interval: 50_000

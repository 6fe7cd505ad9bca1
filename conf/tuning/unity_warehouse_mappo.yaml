# @package _global_
# A Unity scene: each copy is a Unity process, so 4 training copies (one 200-decision episode each per
# batch, 4 minibatches) and 4 evaluation episodes; the paper's budget of 1M environment steps.
algo:
  num_envs: 4
  frames_per_batch: 800
  minibatch_size: 200
train:
  total_frames: 1_000_000
  log_interval: 10_000
  eval_interval: 50_000
  eval_episodes: 4
  checkpoint_interval: 50_000

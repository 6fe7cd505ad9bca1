# @package _global_
# The default run: with algo=ippo on tiny-2ag this takes about 5 minutes on 2 CPU cores and reaches
# a greedy team return of ~18 (random play: ~0.05).
train:
  total_frames: 10_240_000
  log_interval: 256_000
  eval_interval: 1_024_000
  checkpoint_interval: 2_048_000

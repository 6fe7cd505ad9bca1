# @package _global_
# The default run: with algo=ippo on tiny-2ag this takes about 5 minutes on 2 CPU cores. Seed 0
# reached a greedy team return of 18 with 2 torch threads and 2.75 with 1 (random play: 0.05);
# IPPO is seed-sensitive here, see benchmarks/README.md.
train:
  total_frames: 10_240_000
  log_interval: 256_000
  eval_interval: 1_024_000
  checkpoint_interval: 2_048_000

# @package _global_
# VDN on simple_spread: QMIX's settings (conf/tuning/mpe_simple_spread_qmix.yaml) with 16 updates of 256
# transitions per 64 collected (each transition replayed ~64 times) instead of 4. Measured over 3 seeds
# (benchmarks/README.md): 16 updates -38.0 at 200k, 4 updates -42.2; 3-step targets (algo.n_steps=3) did
# not help (-45.1 against -40.9 on seed 0).
defaults:
  - mpe_simple_spread_qmix
  - _self_
algo:
  updates_per_batch: 16

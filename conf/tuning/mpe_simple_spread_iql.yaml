# @package _global_
# IQL on simple_spread: QMIX's settings (conf/tuning/mpe_simple_spread_qmix.yaml).
defaults:
  - mpe_simple_spread_qmix

# @package _global_
# MAPPO on simple_spread: IPPO's settings (conf/tuning/mpe_simple_spread_ippo.yaml).
defaults:
  - mpe_simple_spread_ippo

# @package _global_
# MAPPO on tiny-2ag: IPPO's setting (conf/tuning/tiny_2ag_ippo.yaml), the action mask on. Without it
# (and with an entropy bonus of 0.01) seed 2 of the 20M-step study plateaued at a greedy return of
# 1.38, as IPPO's main job did on one seed in five (benchmarks/README.md).
env:
  action_mask: true

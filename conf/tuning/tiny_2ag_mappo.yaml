# @package _global_
# MAPPO on tiny-2ag: IPPO's setting (conf/tuning/tiny_2ag_ippo.yaml), the action mask on, with
# MAPPO's own entropy bonus (0.01, conf/algo/mappo.yaml). Without the mask seed 2 of the 20M-step
# study plateaued at a greedy return of 1.38, as IPPO's main job did on one seed in five; with the
# mask and 0.01 it learned (benchmarks/README.md).
defaults:
  - tiny_2ag_ippo

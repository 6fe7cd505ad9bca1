# @package _global_
# qmix with its own defaults (conf/algo/qmix.yaml, MLP agents) and any env x algo tuning: a study's grid entry.
defaults:
  - override /algo: qmix

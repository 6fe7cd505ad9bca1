# @package _global_
# random with its own defaults (conf/algo/random.yaml, MLP agents) and any env x algo tuning: a study's grid entry.
defaults:
  - override /algo: random

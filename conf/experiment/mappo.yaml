# @package _global_
# mappo with its own defaults (conf/algo/mappo.yaml, MLP agents) and any env x algo tuning: a study's grid entry.
defaults:
  - override /algo: mappo

# @package _global_
# Study grid entry: mappo with its own defaults (conf/algo/mappo.yaml, MLP agents).
defaults:
  - override /algo: mappo

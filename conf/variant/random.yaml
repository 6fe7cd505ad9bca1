# @package _global_
# Study grid entry: random with its own defaults (conf/algo/random.yaml, MLP agents).
defaults:
  - override /algo: random

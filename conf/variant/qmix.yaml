# @package _global_
# Study grid entry: qmix with its own defaults (conf/algo/qmix.yaml, MLP agents).
defaults:
  - override /algo: qmix

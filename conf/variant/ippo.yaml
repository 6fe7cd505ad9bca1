# @package _global_
# Study grid entry: ippo with its own defaults (conf/algo/ippo.yaml, MLP agents).
defaults:
  - override /algo: ippo

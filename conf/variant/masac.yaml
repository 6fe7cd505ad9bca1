# @package _global_
# Study grid entry: masac with its own defaults (conf/algo/masac.yaml, MLP agents).
defaults:
  - override /algo: masac

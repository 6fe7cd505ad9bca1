# @package _global_
# Study grid entry: iql with its own defaults (conf/algo/iql.yaml, MLP agents).
defaults:
  - override /algo: iql

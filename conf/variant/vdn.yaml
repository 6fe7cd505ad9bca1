# @package _global_
# Study grid entry: vdn with its own defaults (conf/algo/vdn.yaml, MLP agents).
defaults:
  - override /algo: vdn

# @package _global_
# vdn with its own defaults (conf/algo/vdn.yaml, MLP agents) and any env x algo tuning: a study's grid entry.
defaults:
  - override /algo: vdn

# @package _global_
# ippo with its own defaults (conf/algo/ippo.yaml, MLP agents) and any env x algo tuning: a study's grid entry.
defaults:
  - override /algo: ippo

# @package _global_
# iql with its own defaults (conf/algo/iql.yaml, MLP agents) and any env x algo tuning: a study's grid entry.
defaults:
  - override /algo: iql

# @package _global_
# masac with its own defaults (conf/algo/masac.yaml, MLP agents) and any env x algo tuning: a study's grid entry.
defaults:
  - override /algo: masac

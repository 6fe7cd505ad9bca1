# @package _global_
# planner with its own defaults (conf/algo/planner.yaml: the centralised reference, learning nothing): a study's grid entry.
defaults:
  - override /algo: planner

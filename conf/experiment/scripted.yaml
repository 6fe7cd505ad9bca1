# @package _global_
# scripted with its own defaults (conf/algo/scripted.yaml: the continuous warehouse's straight-line script,
# learning nothing): a study's grid entry.
defaults:
  - override /algo: scripted

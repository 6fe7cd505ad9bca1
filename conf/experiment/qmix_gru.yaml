# @package _global_
# QMIX with GRU agents and its own (or the env's tuned) settings: a study's grid entry.
defaults:
  - override /algo: qmix
  - override /model: gru

# @package _global_
# Study grid entry: QMIX with GRU agents and its own (or the env's tuned) settings, no experiment preset.
defaults:
  - override /algo: qmix
  - override /model: gru

# @package _global_
# Study grid entry: QMIX with GRU agents and the paper's default schedule (conf/experiment/paper_default.yaml).
defaults:
  - override /algo: qmix
  - override /model: gru
  - override /experiment: paper_default

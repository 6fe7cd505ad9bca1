# @package _global_
# Study grid entry: QMIX with GRU agents and the paper's optimized schedule (conf/experiment/paper_optimized.yaml).
defaults:
  - override /algo: qmix
  - override /model: gru
  - override /experiment: paper_optimized

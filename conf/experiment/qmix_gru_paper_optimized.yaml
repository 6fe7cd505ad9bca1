# @package _global_
# QMIX with GRU agents and the paper's optimized schedule (conf/experiment/paper_optimized.yaml): a
# study's grid entry. Reports label its runs "qmix+gru [paper_optimized]" (warehouse_marl/reporting/runs.py).
defaults:
  - paper_optimized
  - override /algo: qmix
  - override /model: gru

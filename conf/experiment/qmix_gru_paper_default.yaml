# @package _global_
# QMIX with GRU agents and the paper's default schedule (conf/experiment/paper_default.yaml): a study's
# grid entry. Reports label its runs "qmix+gru [paper_default]" (warehouse_marl/reporting/runs.py).
defaults:
  - paper_default
  - override /algo: qmix
  - override /model: gru

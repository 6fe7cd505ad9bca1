# @package _global_
# PPO on the continuous warehouse's large-16 task: the settings tuned on its default task (3 robots).
defaults:
  - continuous_warehouse_ippo

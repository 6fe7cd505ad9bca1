# The continuous warehouse's crowded task (`large-16`): 16 robots on a 20 x 20 floor with 4 x 3 shelf blocks,
# 24 packages, 12 requested, 4 delivery zones, 200-step episodes; the shaping and action mask of
# continuous_warehouse.yaml. The scale study's continuous section (conf/study/scale.yaml) runs it.
defaults:
  - continuous_warehouse
  - _self_
name: continuous_large_16
task: large-16

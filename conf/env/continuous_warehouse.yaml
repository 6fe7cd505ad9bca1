# The continuous LIDAR warehouse (the paper's Unity stage batched in torch): a 10 x 10 floor, 3 robots,
# 2 x 2 shelf blocks holding 8 packages, 4 requested, 2 delivery zones, 36 LIDAR rays, 200-step
# episodes. Paid +1 per delivered requested package; the potential-based shaping toward each robot's
# target (it telescopes: no cycle of states earns anything) helps learning find the first deliveries.
defaults:
  - continuous_schema
name: continuous_warehouse
task: default
overrides:
  shaping: 0.1

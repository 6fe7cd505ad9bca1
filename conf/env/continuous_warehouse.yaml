# The continuous LIDAR warehouse (the paper's Unity stage batched in torch): a 10 x 10 floor, 3 robots,
# 2 x 2 shelf blocks holding 8 packages, 4 requested, 2 delivery zones, 36 LIDAR rays, 200-step
# episodes. Paid +1 per delivered requested package; the potential-based shaping along the rest of
# each robot's delivery route (it telescopes: no cycle of states earns anything; with the `path`
# potential a pick-up costs nothing) helps learning find the first deliveries, and the action mask
# offers PICKUP_DROP only where it acts. Both measured in benchmarks/README.md ("Learning the
# continuous warehouse"): with the `target` potential IPPO had delivered nothing after 154k-205k steps
# (with and without the mask); with `path` and the mask it delivered from ~100k.
defaults:
  - continuous_schema
name: continuous_warehouse
task: default
action_mask: true
overrides:
  shaping: 0.1
  shaping_potential: path

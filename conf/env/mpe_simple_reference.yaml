# mpe2's simple_reference: 2 agents, each told the other's target landmark (discrete move x say actions).
defaults:
  - mpe_schema
name: mpe_simple_reference
task: simple_reference
overrides:
  local_ratio: 0.5
  max_cycles: 25

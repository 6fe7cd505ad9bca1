# The paper's MPE validation: mpe2's simple_spread, 3 agents, 3 landmarks, local_ratio 0.5, 25-step
# episodes, discrete actions; "state" is mpe2's (the observations concatenated).
defaults:
  - mpe_schema
name: mpe_simple_spread
task: simple_spread
overrides:
  N: 3
  local_ratio: 0.5
  max_cycles: 25

# A small warehouse with short episodes where random play almost never delivers, but a learned
# policy delivers many times: the learning tests' problem.
defaults:
  - rware_schema
name: easy_corridor
task: tiny-2ag
overrides:
  layout: |
    x.x.x
    .....
    ..g..
  n_agents: 2
  request_queue_size: 2
  max_steps: 50

# Uniform random play among the allowed actions (the action mask), learning nothing: the floor of a
# study, trained and evaluated by the same loop as the learners.
defaults:
  - random_schema
name: random
num_envs: 64
frames_per_batch: 6400  # 100 steps of 64 warehouses

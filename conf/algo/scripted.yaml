# The continuous warehouse's straight-line script (turn toward the target, drive, pick up, drop in a zone),
# learning nothing: a reference row of a study, run and evaluated by the same loop as the learners. It drives
# only env family `continuous` (lidar observations); the env's family, task and overrides are copied here so
# that it knows the floor's size, pickup range, zone radius and turn per decision (algorithms/scripted.py).
defaults:
  - scripted_schema
name: scripted
num_envs: 64
frames_per_batch: 6400  # 100 steps of 64 warehouses
env_family: ${env.family}
env_task: ${env.task}
env_overrides: ${env.overrides}

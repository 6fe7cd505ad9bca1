# @package _global_
# mappo (as experiment=mappo) over the central task allocation (env.task_allocation=true: each robot's
# assigned shelf, goal or drop cell appended to its observation, docs/environments/rware.md), so the
# robots learn only to move and to load / unload: the hierarchy's grid entry beside mappo. RWARE only
# (other families refuse it).
defaults:
  - override /algo: mappo
env:
  task_allocation: true

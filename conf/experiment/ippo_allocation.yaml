# @package _global_
# ippo (as experiment=ippo) over the central task allocation (env.task_allocation=true: each robot's
# assigned shelf, goal or drop cell appended to its observation, docs/environments/rware.md), so the
# robots learn only to move and to load / unload: the hierarchy's grid entry beside ippo, e.g.
# 'hydra.sweeper.params.experiment=ippo,ippo_allocation'. RWARE only (other families refuse it).
defaults:
  - override /algo: ippo
env:
  task_allocation: true

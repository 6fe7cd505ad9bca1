# @package _global_
# The MPE validation (the paper's first stage): every algorithm and random play on mpe2's
# simple_spread, study.seeds seeds each, with the budgets and settings of conf/tuning/
# (benchmarks/mpe_validation.py adds the scripted references and the table of results/mpe/).
#
#   warehouse-marl-study mpe                       # the tuned budgets (200k frames; MASAC 30k)
#   warehouse-marl-study mpe study.frames=50000    # one budget for every algorithm
study:
  name: mpe
  frames: null  # null: each algorithm's tuned train.total_frames
  seeds: 3
  protocol: null  # 25-step episodes (conf/env/mpe_simple_spread.yaml)
  variant: ${choice:variant}
resume: auto
train:
  keep_checkpoints: 0
  progress_bar: false
  gif: false
hydra:
  mode: MULTIRUN
  sweep:
    dir: studies/${study.name}/${budget_name:${study.frames}}
    subdir: ${study.variant}/${env.name}/seed_${seed}
  sweeper:
    params:
      variant: masac,qmix,vdn,iql,ippo,mappo,random
      env: mpe_simple_spread
      seed: range(0,${study.seeds})

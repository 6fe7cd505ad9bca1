# @package _global_
# The MPE validation (the paper's first stage): every algorithm and random play on mpe2's
# simple_spread, study.seeds seeds each, with the budgets and settings of conf/tuning/
# (benchmarks/mpe_validation.py adds the scripted references and the table of results/mpe/).
#
#   warehouse-marl-study mpe                       # the tuned budgets (200k frames; MASAC 30k)
#   warehouse-marl-study mpe study.frames=50000 train.total_frames=50000   # one budget for every algorithm
study:
  name: mpe
  # null: each run keeps its tuned train.total_frames (conf/tuning/); for one budget B for every run
  # set both: study.frames=B train.total_frames=B (the run refuses a study.frames it does not train)
  frames: null
  seeds: 3
  protocol: null  # 25-step episodes (conf/env/mpe_simple_spread.yaml)
resume: auto
train:
  keep_checkpoints: 0
  progress_bar: false
  gif: false
hydra:
  mode: MULTIRUN
  sweep:
    dir: studies/${study.name}/${budget_name:${study.frames}}
    subdir: ${hydra:runtime.choices.experiment}/${env.name}/seed_${seed}
  sweeper:
    params:
      experiment: masac,qmix,vdn,iql,ippo,mappo,random
      env: mpe_simple_spread
      seed: range(0,${study.seeds})

# @package _global_
# The continuous warehouse (the paper's Unity stage, batched in torch): QMIX with GRU agents, IPPO and
# random play on the default task (3 robots, 36-ray LIDAR, 200-step episodes), study.seeds seeds each,
# with the budgets and settings of conf/tuning/continuous_warehouse_<algo>.yaml (998,400 frames:
# within the paper's 1M steps).
#
#   warehouse-marl-study continuous                          # the tuned budgets, 3 seeds
#   warehouse-marl-study continuous study.frames=200000 study.seeds=2 hydra/launcher=joblib
study:
  name: continuous
  frames: null  # null: each algorithm's tuned train.total_frames
  seeds: 3
  protocol: null  # 200-step episodes (conf/env/continuous_warehouse.yaml)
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
      variant: random,ippo,qmix_gru
      env: continuous_warehouse
      seed: range(0,${study.seeds})

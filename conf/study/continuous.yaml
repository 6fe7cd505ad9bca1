# @package _global_
# The continuous warehouse (the paper's Unity stage, batched in torch): QMIX with GRU agents, IPPO and
# random play on the default task (3 robots, 36-ray LIDAR, 200-step episodes), study.seeds seeds each,
# with the budgets and settings of conf/tuning/continuous_warehouse_<algo>.yaml (998,400 frames:
# within the paper's 1M steps).
#
#   warehouse-marl-study continuous                          # the tuned budgets, 3 seeds
#   warehouse-marl-study continuous study.frames=200000 train.total_frames=200000 study.seeds=2 hydra/launcher=joblib
study:
  name: continuous
  # null: each run keeps its tuned train.total_frames (conf/tuning/); for one budget B for every run
  # set both: study.frames=B train.total_frames=B (the run refuses a study.frames it does not train)
  frames: null
  seeds: 3
  protocol: null  # 200-step episodes (conf/env/continuous_warehouse.yaml)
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
      experiment: random,ippo,qmix_gru
      env: continuous_warehouse
      seed: range(0,${study.seeds})

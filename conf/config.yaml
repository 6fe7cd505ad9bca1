# warehouse-marl-train: the default run learns tiny-2ag with IPPO on a 2-core CPU.
defaults:
  - train_schema
  - env: tiny_2ag
  - algo: ippo
  - model: mlp
  - logger: csv
  - experiment: default
  - _self_

seed: 0
device: cpu
resume: false
run_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}_${env.task}_s${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${algo.name}_${env.task}_s${seed}
  job:
    chdir: false

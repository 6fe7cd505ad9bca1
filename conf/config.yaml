# warehouse-marl-train: the default run learns tiny-2ag with IPPO on a 2-core CPU.
defaults:
  - train_schema
  - env: tiny_2ag
  - algo: ippo
  - model: mlp
  - logger: csv
  # Settings for one env x algo pair, where they differ from the algorithm's defaults
  # (conf/tuning/<env>_<algo>.yaml, e.g. the MPE validation's budgets); experiments override them.
  - optional tuning: ${env}_${algo}
  - experiment: default
  - _self_

seed: 0
device: cpu
resume: false
run_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}_${env.name}_s${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    # One directory per job: its number plus what it overrides (unique within the sweep, readable).
    subdir: ${job_dir:${hydra.job.num},${hydra.job.override_dirname}}
  job:
    chdir: false
    config:
      override_dirname:
        kv_sep: "="
        item_sep: ","
        exclude_keys: [resume]

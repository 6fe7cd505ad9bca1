# warehouse-marl-train: the default run learns tiny-2ag with IPPO on a 2-core CPU.
#
# Which file wins: each entry of the defaults list below overrides the ones above it, so
#   schema defaults < this file < env, algo, model, logger < tuning < experiment < study < command line.
# An experiment (conf/experiment/NAME.yaml) chooses its algorithm and model (`override /algo: ...`)
# and sets its own keys; it may extend one other experiment. A study (conf/study/NAME.yaml) sweeps
# experiments x envs x seeds as one Hydra multirun.
defaults:
  - train_schema
  - _self_
  - env: tiny_2ag
  - algo: ippo
  - model: mlp
  - logger: csv
  # Settings for one env x algo pair, where they differ from the algorithm's defaults
  # (conf/tuning/<env>_<algo>.yaml, e.g. the MPE validation's budgets); experiments override them.
  - optional tuning: ${env}_${algo}
  - experiment: default
  # warehouse-marl-study NAME: a study's grid, budget and directories (conf/study/).
  - study: null

seed: 0
device: cpu
# false | true (continue checkpoints/last.pt) | a run dir or .pt path | auto (what studies use: skip a
# finished run, resume an interrupted one, start a new one)
resume: false
run_dir: ${output_dir:}
# torch threads per run: auto (the cores this process may use, shared among the jobs the Hydra
# launcher runs at once, less those other processes keep busy; re-checked at every log interval),
# a positive number, or null (torch's default).
threads: auto
# the experiment's name (conf/experiment/), as Hydra chose it: what reports label the run by
experiment: ${choice:experiment,default}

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

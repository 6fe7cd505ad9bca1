# submitit's local executor (hydra-submitit-launcher): every job of the sweep in its own process,
# all started at once, each with cpus_per_task torch threads. Meant for checking a SLURM setup on
# one machine; for a bounded pool of parallel jobs use hydra/launcher=joblib.
defaults:
  - submitit_local
cpus_per_task: 1
timeout_min: 240
submitit_folder: ${hydra.sweep.dir}/.submitit/%j

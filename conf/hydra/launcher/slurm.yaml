# A SLURM cluster through submitit (hydra-submitit-launcher; pip install "warehouse-marl[launchers]").
# One task of 4 cores per run (threads follow cpus_per_task), at most 64 runs at once. Set the
# partition / account of your cluster on the command line:
#   warehouse-marl-study paper hydra/launcher=slurm hydra.launcher.partition=cpu hydra.launcher.account=me
# A run that hits timeout_min is resubmitted (max_num_timeout) and resumes from checkpoints/last.pt:
# studies run with resume=auto.
defaults:
  - submitit_slurm
cpus_per_task: 4
mem_gb: 16
tasks_per_node: 1
nodes: 1
timeout_min: 240
max_num_timeout: 3
array_parallelism: 64
submitit_folder: ${hydra.sweep.dir}/.submitit/%j

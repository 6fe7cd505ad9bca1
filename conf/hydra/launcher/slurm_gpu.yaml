# As slurm.yaml, with one GPU per run (add device=cuda to the command line).
defaults:
  - slurm
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 32

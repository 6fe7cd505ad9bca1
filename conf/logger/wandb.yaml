defaults:
  - logger_schema
backends: [csv, wandb]
wandb:
  mode: offline  # set to online (and `wandb login`) to sync
  project: warehouse-marl

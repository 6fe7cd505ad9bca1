env:
  name: mpe_simple_spread
  family: mpe
  task: simple_spread
  overrides:
    'N': 3
    local_ratio: 0.5
    max_cycles: 25
    dynamic_rescaling: null
  state: native
  action_mask: false
  backend: batched
algo:
  name: random
  lr: 0.0005
  optimizer: adam
  max_grad_norm: 10.0
  gamma: 0.99
  num_envs: 64
  frames_per_batch: 6400
  reward: individual
model:
  name: mlp
  hidden:
  - 64
  - 64
  hidden_size: 64
  critic_hidden:
  - 64
  - 64
  activation: relu
  agent_id: true
logger:
  backends:
  - csv
  wandb:
    mode: offline
    project: warehouse-marl
train:
  total_frames: 200000
  log_interval: 256000
  eval_interval: 1024000
  eval_episodes: 100
  eval_sampled: true
  checkpoint_interval: 2048000
  keep_checkpoints: 0
  progress_bar: false
  gif: false
seed: 1
device: cpu
resume: false
run_dir: studies/mpe/200000_frames/random/mpe_simple_spread/seed_1
threads: 1
experiment: default
study:
  name: mpe
  frames: 200000
  seeds: 3
  protocol: null
  variant: random

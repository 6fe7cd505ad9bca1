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
  name: masac
  lr: 0.001
  optimizer: adam
  max_grad_norm: 10.0
  gamma: 0.95
  num_envs: 16
  frames_per_batch: 128
  reward: individual
  buffer_size: 200000
  batch_size: 128
  updates_per_batch: 32
  warmup_frames: 1000
  standardise_rewards: false
  loss_function: smooth_l1
  target_update: soft
  target_update_interval: 200
  target_tau: 0.005
  n_steps: 1
  symmetry_augmentation: true
  alpha_init: 0.2
  target_entropy_weight: 0.5
  critic: local
model:
  name: mlp
  hidden:
  - 128
  - 128
  hidden_size: 64
  critic_hidden:
  - 128
  - 128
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
  log_interval: 10000
  eval_interval: 50000
  eval_episodes: 100
  eval_sampled: true
  checkpoint_interval: 50000
  keep_checkpoints: 3
  progress_bar: false
  gif: false
seed: 0
device: cpu
resume: false
run_dir: masac_200k_s0
threads: null
experiment: default
study: null

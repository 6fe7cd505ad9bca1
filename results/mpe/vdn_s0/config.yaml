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
  name: vdn
  lr: 0.0005
  optimizer: adam
  max_grad_norm: 10.0
  gamma: 0.95
  num_envs: 8
  frames_per_batch: 64
  reward: team
  buffer_size: 100000
  batch_size: 256
  updates_per_batch: 16
  warmup_frames: 1000
  standardise_rewards: false
  loss_function: l2
  target_update: hard
  target_update_interval: 200
  target_tau: 0.005
  n_steps: 1
  double_q: true
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 50000
  mixing_embed_dim: 32
  hypernet_layers: 2
  hypernet_embed: 64
  hypernet_shared_trunk: false
  seq_len: 64
  sequences_per_update: 32
  burn_in: 0
  stored_hidden: true
  td_lambda: 0.0
  window_starts: anywhere
model:
  name: mlp
  hidden:
  - 128
  - 128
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
run_dir: vdn_s0
threads: 1
experiment: default
study: null

env:
  name: medium_6ag
  family: rware
  task: medium-6ag
  overrides:
    shelf_columns: null
    column_height: null
    shelf_rows: null
    n_agents: null
    msg_bits: null
    sensor_range: null
    request_queue_size: null
    max_inactivity_steps: null
    max_steps: 100
    reward_type: null
    layout: null
    observation_type: null
    image_observation_layers: null
    image_observation_directional: null
    normalised_coordinates: null
  state: concat
  action_mask: true
  compile: false
algo:
  name: qmix
  lr: 0.0005
  optimizer: adam
  max_grad_norm: 10.0
  gamma: 0.99
  num_envs: 64
  frames_per_batch: 640
  reward: team
  buffer_size: 2048000
  batch_size: 4096
  updates_per_batch: 4
  warmup_frames: 0
  standardise_rewards: false
  loss_function: l2
  target_update: hard
  target_update_interval: 200
  target_tau: 0.005
  n_steps: 1
  symmetry_augmentation: false
  double_q: true
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 2000000
  mixing_embed_dim: 32
  hypernet_layers: 2
  hypernet_embed: 64
  hypernet_shared_trunk: true
  seq_len: 100
  sequences_per_update: 32
  burn_in: 0
  stored_hidden: true
  td_lambda: 0.8
  window_starts: episode
model:
  name: gru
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
  total_frames: 4992000
  log_interval: 249600
  eval_interval: 499200
  eval_episodes: 32
  eval_sampled: true
  checkpoint_interval: 998400
  keep_checkpoints: 0
  progress_bar: false
  gif: false
  stop_after_minutes: 83.0
seed: 0
device: cpu
resume: false
run_dir: studies/paper/paper_protocol_4992000_frames/qmix_gru_fast_4x32/medium_6ag/seed_0
threads: 1
experiment: qmix_gru_fast
study:
  name: paper
  frames: 4992000
  seeds: 3
  protocol: paper
  variant: qmix_gru_fast_4x32

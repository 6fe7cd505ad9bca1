env:
  name: continuous_warehouse
  family: continuous
  task: default
  overrides:
    width: null
    height: null
    n_robots: null
    robot_radius: null
    shelf_columns: null
    shelf_rows: null
    shelf_length: null
    shelf_depth: null
    shelf_region: null
    n_packages: null
    request_queue_size: null
    n_zones: null
    zone_radius: null
    zone_y: null
    pickup_range: null
    move_speed: null
    turn_speed_deg: null
    physics_dt: null
    substeps: null
    max_steps: null
    n_rays: null
    lidar_range: null
    lidar_hit_types: null
    observation_layout: null
    reward_type: null
    shaping: 0.1
    shaping_potential: path
    collision_penalty: 0.02
  state: native
  action_mask: true
  compile: false
algo:
  name: qmix
  lr: 0.001
  optimizer: adam
  max_grad_norm: 10.0
  gamma: 0.99
  num_envs: 128
  frames_per_batch: 1280
  reward: team
  buffer_size: 1000000
  batch_size: 4096
  updates_per_batch: 8
  warmup_frames: 0
  standardise_rewards: false
  loss_function: l2
  target_update: hard
  target_update_interval: 40
  target_tau: 0.005
  n_steps: 1
  symmetry_augmentation: false
  double_q: true
  eps_start: 1.0
  eps_end: 0.05
  eps_anneal_frames: 200000
  mixing_embed_dim: 32
  hypernet_layers: 2
  hypernet_embed: 64
  hypernet_shared_trunk: true
  seq_len: 100
  sequences_per_update: 32
  burn_in: 0
  stored_hidden: true
  td_lambda: 0.8
  window_starts: anywhere
model:
  name: gru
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
  total_frames: 998400
  log_interval: 25600
  eval_interval: 102400
  eval_episodes: 32
  eval_sampled: true
  checkpoint_interval: 256000
  keep_checkpoints: 3
  progress_bar: false
  gif: true
seed: 0
device: cpu
resume: false
run_dir: qmix_s0
threads: 2
experiment: default
study: null

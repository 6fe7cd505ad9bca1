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
    collision_penalty: null
  state: native
  action_mask: true
  compile: false
algo:
  name: ippo
  lr: 0.001
  optimizer: adam
  max_grad_norm: 10.0
  gamma: 0.99
  num_envs: 128
  frames_per_batch: 12800
  reward: individual
  epochs: 4
  minibatch_size: 3200
  clip_epsilon: 0.2
  entropy_coef: 0.003
  entropy_coef_end: null
  entropy_anneal_frames: 0
  critic_coef: 1.0
  gae_lambda: 0.95
  advantage_scaling: minibatch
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
  total_frames: 998400
  log_interval: 25600
  eval_interval: 102400
  eval_episodes: 32
  eval_sampled: true
  checkpoint_interval: 256000
  keep_checkpoints: 3
  progress_bar: false
  gif: true
seed: 2
device: cpu
resume: false
run_dir: ippo_s2
threads: 1
experiment: default
study: null

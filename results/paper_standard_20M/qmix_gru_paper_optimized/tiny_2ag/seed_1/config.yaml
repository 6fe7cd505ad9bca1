env:
  name: tiny_2ag
  family: rware
  task: tiny-2ag
  overrides:
    shelf_columns: null
    column_height: null
    shelf_rows: null
    n_agents: null
    msg_bits: null
    sensor_range: null
    request_queue_size: null
    max_inactivity_steps: null
    max_steps: 500
    reward_type: null
    layout: null
    observation_type: null
    image_observation_layers: null
    image_observation_directional: null
    normalised_coordinates: null
  state: concat
  action_mask: false
  compile: false
algo:
  name: qmix
  lr: 0.0005
  optimizer: adam
  max_grad_norm: 10.0
  gamma: 0.99
  num_envs: 50
  frames_per_batch: 500
  reward: team
  buffer_size: 4000000
  batch_size: 32000
  updates_per_batch: 1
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
  eps_anneal_frames: 5000000
  mixing_embed_dim: 32
  hypernet_layers: 2
  hypernet_embed: 64
  hypernet_shared_trunk: false
  seq_len: 100
  sequences_per_update: 320
  burn_in: 0
  stored_hidden: true
  td_lambda: 0.0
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
  total_frames: 20000000
  log_interval: 1000000
  eval_interval: 2000000
  eval_episodes: 32
  eval_sampled: true
  checkpoint_interval: 4000000
  keep_checkpoints: 0
  progress_bar: false
  gif: false
  stop_after_minutes: 7.0
seed: 1
device: cpu
resume: false
run_dir: studies/paper/standard_protocol_20000000_frames/qmix_gru_paper_optimized/tiny_2ag/seed_1
threads: 1
experiment: paper_optimized
study:
  name: paper
  frames: 20000000
  seeds: 3
  protocol: standard
  variant: qmix_gru_paper_optimized

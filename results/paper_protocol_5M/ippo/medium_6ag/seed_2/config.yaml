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
  state: native
  action_mask: true
  compile: false
algo:
  name: ippo
  lr: 0.0005
  optimizer: adam
  max_grad_norm: 10.0
  gamma: 0.99
  num_envs: 512
  frames_per_batch: 25600
  reward: individual
  epochs: 4
  minibatch_size: 6400
  clip_epsilon: 0.2
  entropy_coef: 0.03
  entropy_coef_end: null
  entropy_anneal_frames: 0
  critic_coef: 1.0
  gae_lambda: 0.95
  advantage_scaling: batch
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
  total_frames: 4992000
  log_interval: 249600
  eval_interval: 499200
  eval_episodes: 32
  eval_sampled: true
  checkpoint_interval: 998400
  keep_checkpoints: 0
  progress_bar: false
  gif: false
seed: 2
device: cpu
resume: false
run_dir: studies/paper/paper_protocol_4992000_frames/ippo/medium_6ag/seed_2
threads: 1
experiment: default
study:
  name: paper
  frames: 4992000
  seeds: 3
  protocol: paper
  variant: ippo

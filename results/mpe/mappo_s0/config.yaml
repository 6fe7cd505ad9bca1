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
  name: mappo
  lr: 0.0003
  optimizer: adam
  max_grad_norm: 10.0
  gamma: 0.99
  num_envs: 16
  frames_per_batch: 1600
  reward: individual
  epochs: 4
  minibatch_size: 400
  clip_epsilon: 0.2
  entropy_coef: 0.01
  critic_coef: 1.0
  gae_lambda: 0.95
  normalize_advantage: true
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
  log_interval: 16000
  eval_interval: 48000
  eval_episodes: 100
  checkpoint_interval: 48000
  keep_checkpoints: 3
  progress_bar: false
  gif: false
seed: 0
device: cpu
resume: false
run_dir: mappo_s0

defaults:
  - qmix_schema
name: qmix
lr: 5e-4
gamma: 0.99
reward: team  # a mixer regresses one team value: team only
num_envs: 64
frames_per_batch: 640  # 10 steps of 64 warehouses
buffer_size: 200000
batch_size: 4096
updates_per_batch: 1
double_q: true
target_update: hard
target_update_interval: 200
eps_start: 1.0
eps_end: 0.05
eps_anneal_frames: 50000
mixing_embed_dim: 32
hypernet_layers: 2
hypernet_embed: 64

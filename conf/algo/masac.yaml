defaults:
  - masac_schema
name: masac
lr: 5e-4
gamma: 0.99
reward: individual  # or team: every agent is trained on the team reward
num_envs: 64
frames_per_batch: 640  # 10 steps of 64 warehouses
buffer_size: 200000
batch_size: 4096
updates_per_batch: 1
alpha_init: 0.05
target_entropy_weight: 0.2
target_update: soft
target_tau: 0.005

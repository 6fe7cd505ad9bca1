defaults:
  - ippo_schema
name: ippo
lr: 5e-4
gamma: 0.99
reward: individual  # or team: every agent is trained on the team reward
num_envs: 512
frames_per_batch: 25600  # 50 steps of 512 warehouses
epochs: 4
minibatch_size: 6400
clip_epsilon: 0.2
# 0.03 (was 0.01): the main job (10.24M frames) reaches greedy >= 16 on 4 of seeds 0-4 (16.88, 16.25, 17.53,
# 2.00, 16.62) against 2 of 5 with 0.01 (16.47, 20.66, 2.47, 3.41, 2.75); benchmarks/README.md.
entropy_coef: 0.03
gae_lambda: 0.95
advantage_scaling: batch  # or minibatch | running | percentile | none (see benchmarks/README.md)

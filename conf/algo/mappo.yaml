defaults:
  - ppo_schema
name: mappo
lr: 5e-4
gamma: 0.99
reward: individual  # or team: every agent is trained on the team reward
num_envs: 512
frames_per_batch: 25600  # 50 steps of 512 warehouses
epochs: 4
minibatch_size: 6400
clip_epsilon: 0.2
# 0.03 (was 0.01) as IPPO's: with 0.01, seed 2 of the 20M-step study plateaued at 1.38 (benchmarks/README.md).
entropy_coef: 0.03
gae_lambda: 0.95
advantage_scaling: batch  # or minibatch | running | percentile | none (see benchmarks/README.md)

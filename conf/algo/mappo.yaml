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
# 0.01, not IPPO's 0.03: with the action mask on tiny-2ag, MAPPO's seed 2 plateaued at 0.03 (greedy 1.31 after 20.48M
# steps; 1.41 after 5.12M) and learned at 0.01 (13.16 after 5.12M); benchmarks/README.md.
entropy_coef: 0.01
gae_lambda: 0.95
advantage_scaling: batch  # or minibatch | running | percentile | none (see benchmarks/README.md)

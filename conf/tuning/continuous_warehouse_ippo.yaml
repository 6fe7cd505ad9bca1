# @package _global_
# PPO on the continuous warehouse (200-step episodes): 128 warehouses x 100 steps per batch,
# 4 epochs of 4 minibatches, lr 1e-3 and a small entropy bonus, 998,400 environment steps (the
# paper's 1M). Measured (benchmarks/README.md): lr 3e-4 with entropy 0.01 had barely moved the policy
# (entropy 1.67 of 1.79) after 200k steps, and delivered nothing greedily; lr 1e-3 with entropy 0.003
# delivered greedily from ~300k steps once the env's `path` potential and action mask were on.
algo:
  lr: 1e-3
  num_envs: 128
  frames_per_batch: 12_800
  epochs: 4
  minibatch_size: 3200
  entropy_coef: 0.003
  gae_lambda: 0.95
  advantage_scaling: minibatch  # what the committed results (results/) were trained with
train:
  total_frames: 998_400  # 78 x 12,800 = 780 x 1,280: within the paper's 1M
  log_interval: 25_600
  eval_interval: 102_400
  eval_episodes: 32
  checkpoint_interval: 256_000
model:
  hidden: [128, 128]
  critic_hidden: [128, 128]

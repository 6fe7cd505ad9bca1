# IPPO on RWARE small-4ag (500-step episodes): 32 trials of 2M frames each, median pruning on the
# greedy evaluations every 200k frames; the best 3 re-run on 3 fresh seeds at 5M frames beside the
# defaults (issue 31's first target; docs/tuning.md has the command and the figures).
name: small_4ag_ippo
trials: 32
# the training app's overrides every trial starts from (group choices and keys, as on its command line)
overrides:
  - env=small_4ag
  - algo=ippo
  # the action mask, as every IPPO study of this project runs it (results/paper_protocol_5M: IPPO+mask on
  # small-4ag); without it IPPO's greedy return at 2M frames of 500-step episodes is 0 whatever the rest,
  # so the search would have nothing to rank (the defaults it must beat are IPPO+mask's)
  - env.action_mask=true
  - train.total_frames=2_000_000
  - train.eval_interval=200_000
  - train.log_interval=100_000
  - train.checkpoint_interval=1_000_000
  - train.eval_episodes=16
  - train.keep_checkpoints=0
  - train.gif=false
  - train.progress_bar=false
params:
  algo.lr: {type: float, low: 1e-4, high: 3e-3, log: true}
  algo.entropy_coef: {type: float, low: 1e-3, high: 0.1, log: true}
  algo.clip_epsilon: {type: float, low: 0.1, high: 0.3}
  algo.epochs: {type: int, low: 2, high: 8}
  algo.gae_lambda: {type: float, low: 0.9, high: 0.99}
  algo.reward: {type: categorical, choices: [individual, team]}
  model.hidden: {type: categorical, choices: [[64, 64], [128, 128]]}
pruner:
  name: median
  startup_trials: 5   # trials that finish before any is pruned
  warmup_frames: 400_000  # no trial is pruned before this many frames
sampler:
  seed: 0
  startup_trials: 8   # random trials before TPE models the results
rerun:
  top_k: 3
  seeds: [100, 101, 102]
  frames: 5_000_000
  baseline: true   # the search's starting point (its overrides alone) on the same seeds

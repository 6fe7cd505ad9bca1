# @package _global_
# Exported by warehouse-marl-tune from the study quick (trial 1): re-run on seeds [100] at the search budget in frames, mean eval/team_return -159.03 [-159.03, -159.03] (95 % Student-t interval).
# Rerunning the search rewrites this file; rename it to keep it as it is.
defaults:
- quick
- {override /env: mpe_simple_spread}
- {override /algo: ippo}
- _self_
train: {eval_interval: 640, eval_sampled: false, gif: false, progress_bar: false}
threads: 1
algo: {lr: 0.0015676677195506068, epochs: 3}

# @package _global_
# An ablation (not in the paper study's default grid): qmix_gru_fast_4x32 (conf/experiment/
# qmix_gru_fast_4x32.yaml) with the paper's default epsilon schedule, 1 -> 0.05 over 50,000 steps
# instead of 2M. The paper credits its long schedule (5M steps) with finding the sparse deliveries;
# this asks whether the short one learns nothing once the rest is ours:
#   warehouse-marl-study paper study.frames=4992000 env=tiny_2ag 'hydra.sweeper.params.experiment=qmix_gru_fast_4x32_eps50k'
defaults:
  - qmix_gru_fast_4x32
  - _self_
algo:
  eps_anneal_frames: 50_000

# @package _global_
# Study grid entry (an ablation, not in the paper study's default grid): variant qmix_gru_fast_4x32
# with the paper's default ε schedule, 1 → 0.05 over 50,000 steps instead of 2M. Everything else is
# the 4x32 variant's. The paper credits its long schedule (5M steps) with finding the sparse
# deliveries; this variant asks whether the short one learns nothing once the rest is ours:
#   warehouse-marl-study paper study.frames=4992000 env=tiny_2ag 'hydra.sweeper.params.variant=qmix_gru_fast_4x32_eps50k'
defaults:
  - qmix_gru_fast_4x32  # conf/variant/qmix_gru_fast_4x32.yaml
  - _self_
algo:
  eps_anneal_frames: 50_000

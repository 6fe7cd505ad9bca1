# @package _global_
# The paper's comparative study: QMIX+GRU with the paper's default and optimized schedules, IPPO, MAPPO,
# VDN, IQL, MASAC and random play, on tiny-2ag, small-4ag and medium-6ag, study.seeds seeds each.
#
#   warehouse-marl-study paper                                          # 2M frames x 3 seeds, paper protocol
#   warehouse-marl-study paper study.frames=200000 study.seeds=2 hydra/launcher=joblib
#   warehouse-marl-study paper study.protocol=standard                  # 500-step episodes
#
# Every run gets the same frame budget (study.frames replaces the presets' train.total_frames);
# protocol "paper" is EPyMARL's gymma time limit of 100 steps per episode, "standard" RWARE's 500.
study:
  name: paper
  frames: 2_000_000
  seeds: 3
  protocol: paper
  variant: ${choice:variant}
env:
  overrides:
    max_steps: ${protocol_episode_steps:${study.protocol}}
resume: auto
train:
  log_interval: ${fraction:${study.frames},20}
  eval_interval: ${fraction:${study.frames},10}
  checkpoint_interval: ${fraction:${study.frames},5}
  keep_checkpoints: 0  # checkpoints/last.pt is all a resume needs
  progress_bar: false
  gif: false
hydra:
  mode: MULTIRUN
  sweep:
    dir: studies/${study.name}/${study.protocol}_protocol_${budget_name:${study.frames}}
    # Named by what the run is, not by its job number: a rerun with more seeds finds the old runs.
    subdir: ${study.variant}/${env.name}/seed_${seed}
  sweeper:
    params:
      # Cheapest first: a study stopped early has every variant but the costly QMIX+GRU runs (with
      # the paper's replay batches of 16k / 32k steps per update), which a rerun then resumes.
      variant: random,ippo,mappo,iql,vdn,masac,qmix_gru_fast_4x32,qmix_gru_paper_default,qmix_gru_paper_optimized
      env: tiny_2ag,small_4ag,medium_6ag
      seed: range(0,${study.seeds})

# @package _global_
# The scale study (issue 29): RWARE's ladder from 2 to 128 robots x {random, planner, ippo, mappo, ippo and
# mappo over the task allocation, vdn, qmix},
# the communication cells of issue 30 at 16 and 32 robots, and the continuous warehouse at 16 robots
# (random, the straight-line script, ippo, qmix_gru);
# study.seeds seeds each, greedy evaluation, 500-step RWARE episodes (200 in the continuous warehouse),
# the action mask on. docs/studies.md ("The scale study") has the budget table and how it was measured.
#
#   warehouse-marl-study scale                                    # every section, one run after another
#   WAREHOUSE_MARL_STUDIES=/data/studies warehouse-marl-study scale   # the runs outside the checkout
#   warehouse-marl-study scale study.budget_scale=0.01 study.seeds=1   # the whole grid at 1 % of the budgets
#   warehouse-marl-study scale '~study.sections.continuous'         # leave a section out
#   warehouse-marl-study scale 'study.sections.ppo.env=[tiny_2ag,scale_8ag]'   # fewer rungs in a section
#   warehouse-marl-study export studies/scale/rung_budgets results/scale
#   warehouse-marl-report results/scale --out results/scale/report
#
# The grid is the union of its sections: warehouse-marl-study runs one Hydra multirun per section
# (experiment x env x seed), all into one directory, so VDN and QMIX are never launched above 16 robots.
study:
  name: scale
  frames: null  # the budget depends on the rung: study.budgets
  seeds: 3
  protocol: null  # each env's own episode length: 500 steps on RWARE's rungs, 200 in the continuous warehouse
  # Frames per learning run, by rung (env name): one budget per rung for every learner, chosen so that
  # its slowest learner's run takes <= 50 min of one core (benchmarks/scale_budgets.py measured frames per
  # CPU-second; the table is in docs/studies.md). Multiples of 25,600 (IPPO's batch; every other batch divides it).
  budgets:
    tiny_2ag: 14_003_200     # QMIX 4,708 frames per CPU-second: 50 min
    small_4ag: 9_984_000     # QMIX 3,345
    medium_6ag: 7_808_000    # QMIX 2,618
    scale_8ag: 5_913_600     # QMIX 1,989
    scale_16ag: 2_867_200    # QMIX 965
    scale_32ag: 2_252_800    # MAPPO 773 (64-warehouse batches)
    scale_64ag: 896_000      # MAPPO 316
    scale_128ag: 358_400     # MAPPO 131
    continuous_large_16: 4_249_600  # IPPO 1,433 (QMIX+GRU 3,826)
  # Methods that learn nothing, by algo.name: one episode of collection in each of their warehouses (random 64
  # and the planner 4 on RWARE's 500-step rungs; the straight-line script 64 in the continuous warehouse's
  # 200-step episodes), whatever the rung; their figure is the final greedy evaluation.
  fixed_budgets:
    random: 32_000
    planner: 2_000
    scripted: 12_800
  budget_scale: 1.0  # a factor on every budget (rounded down to whole batches, at least one)
  sections:
    references:  # learning nothing: random play (the floor) and the centralised planner (the reference)
      experiment: [random, planner]
      env: [tiny_2ag, small_4ag, medium_6ag, scale_8ag, scale_16ag, scale_32ag, scale_64ag, scale_128ag]
    ppo:  # parameter-shared actors with agent ids; the algorithms' batches (512 warehouses x 50 steps)
      experiment: [ippo, mappo]
      env: [tiny_2ag, small_4ag, medium_6ag, scale_8ag, scale_16ag]
    ppo_large:  # from 32 robots, 64 warehouses x 50 steps a batch: MAPPO peaks at 1.2 / 1.8 / 3.5 GB with 64, mostly the batch
      experiment: [ippo, mappo]
      env: [scale_32ag, scale_64ag, scale_128ag]
      overrides: [algo.num_envs=64, algo.frames_per_batch=3200, algo.minibatch_size=800]
    allocation:  # issue 29, part 4: the central task allocation (env.task_allocation=true) under IPPO / MAPPO
      experiment: [ippo_allocation, mappo_allocation]
      env: [tiny_2ag, small_4ag, medium_6ag, scale_8ag, scale_16ag]
    allocation_large:  # the same from 32 robots, with ppo_large's batches
      experiment: [ippo_allocation, mappo_allocation]
      env: [scale_32ag, scale_64ag, scale_128ag]
      overrides: [algo.num_envs=64, algo.frames_per_batch=3200, algo.minibatch_size=800]
    value_decomposition:  # MLP agents on the concatenated observations; never above 16 robots (issue 29, part 3)
      experiment: [vdn, qmix]
      env: [tiny_2ag, small_4ag, medium_6ag, scale_8ag, scale_16ag]
      overrides: [env.state=concat]
    communication:  # issue 30, part 4: IPPO with learned messages and with one RWARE message bit, beside ppo's ippo
      experiment: [ippo_tarmac, ippo_msg_bits]
      env: [scale_16ag]
    communication_large:  # the same at 32 robots, with ppo_large's batches (its ippo's)
      experiment: [ippo_tarmac, ippo_msg_bits]
      env: [scale_32ag]
      overrides: [algo.num_envs=64, algo.frames_per_batch=3200, algo.minibatch_size=800]
    continuous:  # the continuous warehouse at 16 robots (each learner's tuned settings, conf/tuning/), with its
      # straight-line script (algo=scripted, learning nothing) beside random play
      experiment: [random, scripted, ippo, qmix_gru]
      env: [continuous_large_16]
env:
  action_mask: true
resume: auto
train:
  total_frames: ${study_budget:${study.budgets},${study.fixed_budgets},${env.name},${algo.name},${study.budget_scale},${algo.frames_per_batch}}
  log_interval: ${fraction:${train.total_frames},20}
  eval_interval: ${fraction:${train.total_frames},10}
  checkpoint_interval: ${fraction:${train.total_frames},5}
  eval_episodes: 16  # warehouses per greedy evaluation (the planner's costs ~0.15 s a step at 128 robots)
  keep_checkpoints: 0  # checkpoints/last.pt is all a resume needs
  progress_bar: false
  gif: false
hydra:
  mode: MULTIRUN
  sweep:
    # WAREHOUSE_MARL_STUDIES puts the runs outside the checkout (a fresh clone does not lose them);
    # hydra.sweep.dir=DIR sets the whole directory.
    dir: ${oc.env:WAREHOUSE_MARL_STUDIES,studies}/${study.name}/${budget_scale_name:${study.budget_scale}}
    subdir: ${hydra:runtime.choices.experiment}/${env.name}/seed_${seed}
  sweeper:
    params:
      # warehouse-marl-study sets experiment and env from each section of study.sections
      experiment: random
      env: tiny_2ag
      seed: range(0,${study.seeds})

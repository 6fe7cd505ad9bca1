# @package _global_
# ippo (as experiment=ippo) with one RWARE message bit per robot (env.overrides.msg_bits=1: a second action
# factor each robot sets and the others read in their observations; the PPO actor has one head per factor):
# a study's grid entry beside ippo and ippo_tarmac (conf/study/scale.yaml, the communication section).
defaults:
  - override /algo: ippo
env:
  overrides:
    msg_bits: 1

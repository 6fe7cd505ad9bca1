# IQL: QMIX's settings (conf/algo/qmix.yaml) without a mixer (its keys go unread), each agent on its own reward.
defaults:
  - iql_schema
  - qmix
  - _self_
name: iql
reward: individual  # or team: every agent is trained on the team reward

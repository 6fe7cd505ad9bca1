# VDN: QMIX's settings (conf/algo/qmix.yaml) with a sum for a mixer (the mixer's keys go unread).
defaults:
  - vdn_schema
  - qmix
  - _self_
name: vdn

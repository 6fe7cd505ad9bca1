# @package _global_
# iql on a Unity scene: the same copies and budget as QMIX's (conf/tuning/unity_warehouse_qmix.yaml).
defaults:
  - unity_warehouse_qmix

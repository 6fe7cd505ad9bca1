# @package _global_
# MAPPO on a Unity scene: the same copies, batches and budget as IPPO's (conf/tuning/unity_warehouse_ippo.yaml).
defaults:
  - unity_warehouse_ippo

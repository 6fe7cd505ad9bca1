# A Ray instance started on this machine for the sweep (hydra-ray-launcher; pip install
# "warehouse-marl[ray]"): Ray runs as many runs at once as it has CPUs (ray.init.num_cpus, null:
# every core), each reserving ray.remote.num_cpus cores and using that many torch threads.
defaults:
  - ray
ray:
  init:
    address: null
    num_cpus: null
  remote:
    num_cpus: 1

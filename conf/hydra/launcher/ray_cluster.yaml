# A running Ray cluster (`ray start --head` on one node, `ray start --address=HEAD:6379` on the
# others; hydra-ray-launcher, pip install "warehouse-marl[ray]" on every node). address=auto joins
# the cluster this machine belongs to (or RAY_ADDRESS). Each run reserves 4 cores and uses 4 torch
# threads. Runs write relative to the worker's working directory: give the sweep a directory every
# node shares, e.g. hydra.sweep.dir=/shared/studies/paper.
defaults:
  - ray
ray:
  init:
    address: auto
  remote:
    num_cpus: 4

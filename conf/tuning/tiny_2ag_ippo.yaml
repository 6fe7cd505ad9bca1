# @package _global_
# IPPO on tiny-2ag: the action mask on (env.action_mask: a toggle only where it picks up or puts
# down a shelf, a forward move only where one is possible; a function of the agent's own
# observation, so it adds no information). Without it the main job (10.24M frames) plateaued on
# one seed in five whatever the entropy schedule or network size (64 x 64: seed 3, greedy 2.00;
# 128 x 128: seed 4, 1.81): the agents deliver, then wander with the delivered shelf instead of
# putting it back (benchmarks/shelf_handling.py). With the mask, a high toggle logit while carrying
# puts the shelf down at the first free shelf cell the agent passes. Measured on tiny-2ag
# (benchmarks/README.md, "IPPO stalls"); the other layouts keep the env's default.
env:
  action_mask: true

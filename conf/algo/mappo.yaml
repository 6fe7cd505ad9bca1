# MAPPO: IPPO's settings (conf/algo/ippo.yaml) with a critic that reads the global state.
defaults:
  - mappo_schema
  - ippo
  - _self_
name: mappo
# 0.01, not IPPO's 0.03: with the action mask on tiny-2ag, MAPPO's seed 2 plateaued at 0.03 (greedy 1.31 after 20.48M
# steps; 1.41 after 5.12M) and learned at 0.01 (13.16 after 5.12M); benchmarks/README.md.
entropy_coef: 0.01

# @package _global_
# Study variant (outside the default grid since qmix_gru_fast_4x32, which splits its replay into four
# updates, learns faster; results/paper_protocol_5M holds both): QMIX with GRU agents, our tuned
# settings (conf/experiment/qmix_gru_fast.yaml: TD(lambda) targets, epsilon over 2M steps, 20
# replayed steps per collected frame) plus what the paper's
# protocol and value decomposition gain from: the action mask (an epsilon-random action is never one
# that certainly does nothing, and the greedy argmax never picks one), the agents' observations
# concatenated as the mixer's state (EPyMARL's; 1.6x faster updates than the grid), and windows
# that start at an episode start (on 100-step episodes every window is one whole episode).
defaults:
  - override /algo: qmix
  - override /model: gru
  - override /experiment: qmix_gru_fast
env:
  action_mask: true
  state: concat
algo:
  window_starts: episode

# Recurrent agents for qmix / vdn / iql: Linear -> ReLU -> GRU(hidden_size) -> Linear, shared by
# the agents (with a one-hot id). Training replays sequences (algo.seq_len, algo.sequences_per_update,
# algo.burn_in, algo.stored_hidden, algo.td_lambda).
defaults:
  - model_schema
name: gru
hidden_size: 64
agent_id: true

defaults:
  - model_schema
name: mlp
hidden: [64, 64]
critic_hidden: [64, 64]
activation: relu
agent_id: true

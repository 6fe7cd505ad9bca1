# RWARE medium-6ag (500-step episodes, rware's default). The paper's protocol: env.overrides.max_steps=100.
defaults:
  - rware_schema
name: medium_6ag
task: medium-6ag

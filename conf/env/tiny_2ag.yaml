# RWARE tiny-2ag (500-step episodes, rware's default). The paper's protocol: env.overrides.max_steps=100.
defaults:
  - rware_schema
name: tiny_2ag
task: tiny-2ag

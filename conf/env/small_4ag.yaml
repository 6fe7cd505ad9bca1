# RWARE small-4ag (500-step episodes, rware's default). The paper's protocol: env.overrides.max_steps=100.
defaults:
  - rware_schema
name: small_4ag
task: small-4ag

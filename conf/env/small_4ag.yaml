defaults:
  - env_schema
task: small-4ag

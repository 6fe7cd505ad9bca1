defaults:
  - env_schema
task: tiny-2ag

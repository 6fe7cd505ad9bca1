defaults:
  - env_schema
task: medium-6ag

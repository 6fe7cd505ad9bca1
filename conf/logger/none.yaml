defaults:
  - logger_schema
backends: []

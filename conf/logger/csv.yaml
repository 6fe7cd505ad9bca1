defaults:
  - logger_schema
backends: [csv]

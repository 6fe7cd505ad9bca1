# VMAS transport (needs pip install 'warehouse-marl[vmas]'): agents push a package to a goal together.
defaults:
  - vmas_schema
name: vmas_transport
task: transport
overrides:
  max_steps: 200

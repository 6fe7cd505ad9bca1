# VMAS navigation (needs pip install 'warehouse-marl[vmas]'): agents with LIDAR reach their goals;
# natively batched torch. No native state: centralised algorithms see the observations concatenated.
defaults:
  - vmas_schema
name: vmas_navigation
task: navigation
overrides:
  max_steps: 100

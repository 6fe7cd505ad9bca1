# A Unity ML-Agents scene (needs pip install 'warehouse-marl[unity]'): the paper's 3D warehouse
# (behavior QMIXWarehouse: 3 robots, 36 observations, 6 discrete actions, 200 decisions) or your own.
# warehouse-marl-train env=unity_warehouse env.file_name=path/to/Build algo=qmix
# (conf/tuning/unity_warehouse_<algo>.yaml: 4 training + 4 evaluation copies, the paper's 1M steps).
# Each copy is a Unity process on port base_port + worker id; leave env.file_name null to connect to
# the Editor (one copy: algo.num_envs=1 train.eval_episodes=1). No global state of its own: centralised
# algorithms see the agents' observations concatenated.
defaults:
  - unity_schema
name: unity_warehouse
task: QMIXWarehouse  # the agents' Behavior Name
file_name: null
worker_id: 0
base_port: null  # ML-Agents' default: 5005 for builds, 5004 for the Editor
no_graphics: true
time_scale: 20.0
timeout_wait: 60
max_steps: 200
reward_signal: both  # reward | group_reward | both
max_copies: 32  # Unity processes in all (training + evaluation copies)
stats: []  # StatsRecorder keys logged per episode, e.g. [deliveries]
overrides: {}  # environment parameters sent to the scene: +env.overrides.NAME=FLOAT

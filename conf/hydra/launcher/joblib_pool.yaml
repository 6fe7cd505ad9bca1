# joblib (hydra-joblib-launcher): n_jobs runs at a time on this machine, in worker processes; each
# run gets (cores // n_jobs) torch threads (conf/config.yaml: threads). hydra/launcher=joblib is
# the plugin's own default (one run per core); this sets the pool size explicitly:
#   warehouse-marl-study paper hydra/launcher=joblib_pool hydra.launcher.n_jobs=4
defaults:
  - joblib
n_jobs: 2

# The primary configuration of `python -m mrenvs.integrations.benchmarl`: BenchMARL's own
# (benchmarl/conf/config.yaml), with BenchMARL's groups (experiment, algorithm, model) on the
# search path next to this folder's task group (task/mrenvs/<task>.yaml).
defaults:
  - experiment: base_experiment
  - algorithm: ???
  - task: ???
  - model: layers/mlp
  - model@critic_model: layers/mlp
  - _self_

hydra:
  searchpath:
    - pkg://benchmarl.conf

seed: 0

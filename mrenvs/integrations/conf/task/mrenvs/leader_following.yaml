# BenchMARL task mrenvs/leader_following: keyword arguments of the task's configuration
# (mrenvs.parallel_env("leader_following", **these)); by default its benchmark configuration,
# mrenvs.task_entry("leader_following").benchmark_config.
# Any other keyword of the task may be added; see help(mrenvs.task_module("leader_following")).
scenario: random
n_agents: 3
sampling: random
episode_time: 50.0

# BenchMARL task mrenvs/target_enclosing: keyword arguments of the task's configuration
# (mrenvs.parallel_env("target_enclosing", **these)); by default its benchmark configuration,
# mrenvs.task_entry("target_enclosing").benchmark_config.
# Any other keyword of the task may be added; see help(mrenvs.task_module("target_enclosing")).
scenario: random
n_agents: 6

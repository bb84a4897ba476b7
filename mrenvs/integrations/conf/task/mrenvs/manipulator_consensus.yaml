# BenchMARL task mrenvs/manipulator_consensus: keyword arguments of the task's configuration
# (mrenvs.parallel_env("manipulator_consensus", **these)); by default its benchmark configuration,
# mrenvs.task_entry("manipulator_consensus").benchmark_config.
# Any other keyword of the task may be added; see help(mrenvs.task_module("manipulator_consensus")).
scenario: random
episode_time: 5.0

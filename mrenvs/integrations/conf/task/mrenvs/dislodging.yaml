# BenchMARL task mrenvs/dislodging: keyword arguments of the task's configuration
# (mrenvs.parallel_env("dislodging", **these)); by default its benchmark configuration,
# mrenvs.task_entry("dislodging").benchmark_config.
# Any other keyword of the task may be added; see help(mrenvs.task_module("dislodging")).
case: random

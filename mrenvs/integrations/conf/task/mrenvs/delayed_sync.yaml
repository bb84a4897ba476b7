# BenchMARL task mrenvs/delayed_sync: keyword arguments of the task's configuration
# (mrenvs.parallel_env("delayed_sync", **these)); by default its benchmark configuration,
# mrenvs.task_entry("delayed_sync").benchmark_config.
# Any other keyword of the task may be added; see help(mrenvs.task_module("delayed_sync")).
episode_time: 10.0
init_noise_deg: 5.0
metric_window: 5.0

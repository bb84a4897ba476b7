"""The simulation kernel: the task interface, the batched simulator and its integrator, the
observation and message channels, configurations, layouts, metrics and episode statistics.

The faces that present a task to a library (PettingZoo, Gymnasium) are :mod:`mrenvs.faces`,
one layer above the tasks; nothing here imports them.
"""

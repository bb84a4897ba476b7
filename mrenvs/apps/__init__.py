"""The apps, above the library: the grader (:mod:`mrenvs.apps.grade`, its parts
:mod:`mrenvs.apps.grading`, the exercises and starters :mod:`mrenvs.apps.assignments`) and
the live viewer (:mod:`mrenvs.apps.play`).

Only the apps may use the experts (:mod:`baselines`) and the learning code's policy loaders
(:mod:`agents.policies`); nothing in the simulation, the faces or the tasks imports them.
"""

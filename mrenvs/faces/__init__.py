"""The faces: a task as a PettingZoo parallel or AEC env, a Gymnasium env or vector env (team,
ego and residual forms), with their infos, rendering and the expert registry the ego faces
ask for teammates.

They sit above the tasks (:mod:`mrenvs.tasks`) and below the versioned modules that build a
task's entry points with them (:mod:`mrenvs.faces.entry`); the kernel they drive is
:mod:`mrenvs.core`.
"""

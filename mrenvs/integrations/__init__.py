"""Bridges from mrenvs to the multi-agent RL libraries of the PyTorch ecosystem.

* :mod:`mrenvs.integrations.torchrl`: a native batched TorchRL environment over the batched
  core (:class:`~mrenvs.integrations.torchrl.MultiRobotEnv`) and the PettingZoo-wrapper route
  (:func:`~mrenvs.integrations.torchrl.make_env`).
* :mod:`mrenvs.integrations.benchmarl`: every task as a BenchMARL task,
  ``mrenvs/<task>`` (the task YAML files are in ``conf/task/mrenvs/``).

They need the ``marl`` extra (torchrl, tensordict; BenchMARL installed without its
dependencies, see the README). ``import mrenvs`` never imports this package, and nothing in
:mod:`mrenvs` imports it (the import contracts in ``pyproject.toml``), so torch stays optional.
"""

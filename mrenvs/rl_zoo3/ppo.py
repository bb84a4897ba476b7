"""PPO's rl-zoo3 hyperparameters for every mrenvs id: ``--conf-file mrenvs.rl_zoo3.ppo``
(rl-zoo3 reads a module's ``hyperparams``; the values are ``ppo.yml``'s)."""

from __future__ import annotations

from . import load

hyperparams = load("ppo")

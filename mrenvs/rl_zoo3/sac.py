"""SAC's rl-zoo3 hyperparameters for every mrenvs id: ``--conf-file mrenvs.rl_zoo3.sac``
(rl-zoo3 reads a module's ``hyperparams``; the values are ``sac.yml``'s)."""

from __future__ import annotations

from . import load

hyperparams = load("sac")

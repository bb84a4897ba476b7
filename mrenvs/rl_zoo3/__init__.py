"""rl-zoo3 hyperparameters for every mrenvs Gymnasium id, shipped with the package.

`rl-zoo3 <https://github.com/DLR-RM/rl-baselines3-zoo>`_ trains any registered Gymnasium id as it
is; it only needs the id's hyperparameters in its own format (a YAML file of ``{env id: {...}}``
per algorithm, ``--conf-file``). This package holds one such file per algorithm,
:data:`ALGOS` (``ppo.yml``, ``sac.yml``: an entry for every id of :data:`mrenvs.TASKS`), and a
module per algorithm that rl-zoo3 can read as its ``--conf-file`` (a module name, no path)::

    pip install -e ".[zoo]"
    python -m rl_zoo3.train --algo ppo --env mrenvs/TargetEnclosingResidual-v0 \\
        --gym-packages mrenvs --conf-file mrenvs.rl_zoo3.ppo -n 5000
    python -m rl_zoo3.enjoy --algo ppo --env mrenvs/TargetEnclosingResidual-v0 \\
        --gym-packages mrenvs -f logs --no-render

``python -m mrenvs.rl_zoo3 ppo`` prints the YAML file's path, for tools that want a file.
Nothing here imports rl-zoo3; reading the files needs PyYAML (the ``zoo`` extra brings both).
"""

from __future__ import annotations

from importlib import resources
from typing import Any

#: the algorithms with a hyperparameter file here
ALGOS = ("ppo", "sac")


def conf_file(algo: str) -> str:
    """The path of ``algo``'s rl-zoo3 hyperparameter file (``<algo>.yml`` in this package)."""
    if algo not in ALGOS:
        raise ValueError(f"no rl-zoo3 hyperparameters for algo {algo!r}; algos: {', '.join(ALGOS)}")
    return str(resources.files(__name__).joinpath(f"{algo}.yml"))


def load(algo: str) -> dict[str, Any]:
    """``algo``'s hyperparameters, ``{gym id: {name: value}}``, as rl-zoo3 reads them (the
    shared ``_`` blocks merged in and left out)."""
    import yaml  # the zoo extra; imported here so that listing the files needs no PyYAML

    with open(conf_file(algo), encoding="utf-8") as f:
        table = yaml.safe_load(f)
    return {key: dict(value) for key, value in table.items() if not key.startswith("_")}


__all__ = ["ALGOS", "conf_file", "load"]

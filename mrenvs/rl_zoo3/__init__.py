"""rl-zoo3 hyperparameters for every mrenvs Gymnasium id, shipped with the package.

`rl-zoo3 <https://github.com/DLR-RM/rl-baselines3-zoo>`_ trains any registered Gymnasium id as it
is; it only needs the id's hyperparameters in its own format (a YAML file of ``{env id: {...}}``
per algorithm, ``--conf-file``). This package holds one such file per algorithm,
:data:`ALGOS` (``ppo.yml``, ``sac.yml``: an entry for the ids of the tasks they were written
for), and a module per algorithm that rl-zoo3 can read as its ``--conf-file`` (a module name,
no path), which covers every registered id: an id without an entry in the file (a new task's)
gets the file's shared block ``_<algo>``, or ``_<algo>_residual`` for a residual face where the
file has one (:func:`default_block`)::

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


def default_block(algo: str, face: Any, blocks: dict[str, Any]) -> str:
    """The shared block of ``algo``'s file that an id of ``face`` without an entry gets:
    ``_<algo>_residual`` for a residual face where the file has it, else ``_<algo>``."""
    from ..core.registry import parse_face

    residual = parse_face(face)[0].endswith("residual")
    return f"_{algo}_residual" if residual and f"_{algo}_residual" in blocks else f"_{algo}"


def load(algo: str) -> dict[str, Any]:
    """``algo``'s hyperparameters for every registered Gymnasium id, ``{gym id: {name: value}}``,
    as rl-zoo3 reads them: the file's entries (the shared ``_`` blocks merged in and left out)
    and, for an id the file does not list, its :func:`default_block`."""
    import yaml  # the zoo extra; imported here so that listing the files needs no PyYAML

    from ..catalog import version_entries

    with open(conf_file(algo), encoding="utf-8") as f:
        table = yaml.safe_load(f)
    out = {key: dict(value) for key, value in table.items() if not key.startswith("_")}
    for entry in version_entries():
        for gym_id, face in entry.gym_ids.items():
            if gym_id not in out:
                out[gym_id] = dict(table[default_block(algo, face, table)])
    return out


__all__ = ["ALGOS", "conf_file", "default_block", "load"]

"""``python train.py``: train (:mod:`agents.training.train`), or run a Ray Tune sweep
(:mod:`agents.training.sweep`).

    python train.py --task target_enclosing --algo ppo ...   # agents.training.train.main
    python train.py sweep --config sweeps/NAME.yaml          # agents.training.sweep.main

The dispatch lives here, above both, so the sweep (which trains and evaluates with
:mod:`agents.training.train`'s own code) and the trainer do not import each other.
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> None:
    """Run ``train.py``'s command line: ``sweep ...`` goes to the sweep, the rest to training."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["sweep"]:
        from .sweep import main as sweep_main

        sweep_main(argv[1:])
        return
    from .train import main as train_main

    train_main(argv)


if __name__ == "__main__":
    main()

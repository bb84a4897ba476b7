"""Train a learned agent on an mrenvs task: see ``python train.py --help``
(``python train.py sweep --config FILE`` runs a Ray Tune sweep)."""

from agents.training.cli import main

if __name__ == "__main__":
    main()

"""Train a learned agent on an mrenvs task: see ``python train.py --help``."""

from agents.train import main

if __name__ == "__main__":
    main()

"""``python -m mrenvs.rl_zoo3 ALGO``: print the path of ALGO's rl-zoo3 hyperparameter file."""

from __future__ import annotations

import argparse

from . import ALGOS, conf_file


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m mrenvs.rl_zoo3", description=__doc__)
    parser.add_argument("algo", choices=ALGOS, help="the algorithm whose file to print")
    print(conf_file(parser.parse_args(argv).algo))


if __name__ == "__main__":
    main()

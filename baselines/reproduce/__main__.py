"""``python -m baselines.reproduce TASK [OUT_DIR]``: the paper's figures of one task (or ``all``)."""

from __future__ import annotations

import argparse

import mrenvs

from . import draw_paper_figures


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m baselines.reproduce", description=__doc__)
    p.add_argument("task", choices=[*mrenvs.TASKS, "all"])
    p.add_argument("out_dir", nargs="?", default="out/figures")
    args = p.parse_args(argv)
    for task in mrenvs.TASKS if args.task == "all" else (args.task,):
        for path in draw_paper_figures(task, args.out_dir):
            print(path)


if __name__ == "__main__":
    main()

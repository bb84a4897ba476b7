"""Wall time of the expert on many paper-length target_enclosing episodes, as one batch.

    python -m benchmarks.expert_batch [--episodes 1000] [--scenario random]

Runs ``--episodes`` envs of 150 s (3000 control periods) with the batched expert in
the loop and prints the wall time and the episode metrics' spread.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from agents.evaluation.benchmark import evaluate


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--scenario", default="random")
    args = p.parse_args(argv)
    start = time.perf_counter()
    res = evaluate("target_enclosing", "expert", list(range(args.episodes)),
                   config={"scenario": args.scenario})
    wall = time.perf_counter() - start
    radius = np.array([s["radius_error_max"] for s in res.summaries])
    print(f"{args.episodes} episodes of {res.summaries[0]['time']:.0f} s in {wall:.1f} s wall "
          f"({args.episodes * 3000 / wall:.3g} env-steps/s with the expert)")
    print(f"radius_error_max: median {np.median(radius):.4f} m, 90th percentile "
          f"{np.percentile(radius, 90):.4f} m")


if __name__ == "__main__":
    main()

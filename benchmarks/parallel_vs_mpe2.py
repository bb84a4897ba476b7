"""Single-env PettingZoo throughput: every mrenvs task next to MPE2's simple_spread_v3.

Both run in this process, interleaved in rounds, with pre-drawn uniform random actions
(so action sampling does not count), through the public ``parallel_env`` API and
with auto-reset on episode end. Prints env-steps/s and the ratio to MPE2
(N = 6, continuous actions) measured in the same run.

    python -m benchmarks.parallel_vs_mpe2 [--seconds 3] [--rounds 3]

MPE2 is in the ``bench`` extra (``pip install mpe2``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import mrenvs


def steps_per_second(make_env, seconds: float, n_actions: int = 4096) -> float:
    env = make_env()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    spaces = {a: env.action_space(a) for a in env.possible_agents}
    pool = {a: rng.uniform(s.low, s.high, size=(n_actions,) + s.shape).astype(np.float32)
            for a, s in spaces.items()}
    steps, k = 0, 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(100):
            if not env.agents:
                env.reset()
            env.step({a: pool[a][k] for a in env.agents})
            k = (k + 1) % n_actions
        steps += 100
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="timing window per round")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median kept)")
    parser.add_argument("--tasks", default="all")
    args = parser.parse_args()
    from benchmarks.throughput import mpe2_simple_spread

    simple_spread = mpe2_simple_spread()
    if simple_spread is None:
        raise SystemExit("mpe2 is not installed: pip install 'mrenvs[bench]'")

    def mpe():
        return simple_spread.parallel_env(N=6, continuous_actions=True, max_cycles=25)

    tasks = mrenvs.TASKS if args.tasks == "all" else tuple(args.tasks.split(","))
    makers = {"mpe2 simple_spread (N=6)": mpe}
    for name in tasks:
        kwargs = {"n_agents": 6} if name == "target_enclosing" else {}
        makers[name] = lambda name=name, kwargs=kwargs: mrenvs.parallel_env(name, **kwargs)
    results: dict[str, list[float]] = {k: [] for k in makers}
    for _ in range(args.rounds):
        for key, make in makers.items():
            results[key].append(steps_per_second(make, args.seconds))
    base = float(np.median(results["mpe2 simple_spread (N=6)"]))
    print(f"{'env':36s} {'env-steps/s':>12s} {'ratio vs MPE2':>14s}")
    for key, vals in results.items():
        rate = float(np.median(vals))
        print(f"{key:36s} {rate:12.0f} {rate / base:14.2f}")


if __name__ == "__main__":
    main()

"""Expert-vs-learned benchmark: every policy on the same seeded episodes, the tasks' own metrics.

    python -m agents.evaluation.benchmark --tasks all --policies expert,zero,random --episodes 5 \\
        --out out/bench

Each (task, policy) pair runs all its episodes as one batch of the batched
simulator (row ``i`` is exactly the single env reset with ``seed + i``). The
episode summaries come from the task's ``summary`` hook, the same code that fills
``infos[agent]["episode_summary"]`` (every face's summary key) for every policy. Writes, under ``--out``:
``benchmark.md`` and ``benchmark.csv`` (mean and 95 % bootstrap confidence
interval per metric), ``<task>_bars.png`` (main metrics per policy),
``<task>_timeseries.png`` (the main error over time, first episode of each
policy) and ``<task>_expert_frame.png`` (a rendered frame of the expert run); and, over
the seeds of each method, ``aggregate.md`` / ``aggregate.csv`` (IQM, mean and probability
of improvement over the expert with hierarchical-bootstrap intervals over the training seeds,
:mod:`agents.reporting.statistics`; episodes that ended early score by each metric's declared rule),
``episodes.csv`` (every episode's main metrics, exact), ``<task>_profile.png`` (performance
profiles) and ``<task>_learning.png`` (the zoo's learning curves).

Policies: ``expert`` (the paper's controller, ``baselines.make_expert_core``),
``zero`` (all-zero normalised actions), ``random`` (uniform, seeded), learned
checkpoints ``ppo:PATH`` / ``sac:PATH`` / ``recurrent_ppo:PATH`` (see :mod:`agents.policies.sb3_policy`)
and the zoo's ``zoo:TASK/METHOD`` (every seed of a method, :mod:`agents.policies.zoo`) or
``zoo:TASK/METHOD/seed_K``. ``--from-zoo`` regenerates docs/RESULTS.md's tables and plots
from the zoo without training (``bash benchmarks/results.sh --from-zoo`` also rewrites
docs/RESULTS.md).
"""

from __future__ import annotations

import csv
import pickle
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs
from mrenvs.core.episodes import run_episodes
from mrenvs.core.sim import BatchedSim
from mrenvs.core.validation import ActionError
from mrenvs.faces.parallel import public_info

from ..argparsing import Parser, non_negative_int, positive_int, program
from ..policies.specs import make_batch_policy
from ..reporting.lineup import DOC_EPISODES, MIN_SEEDS, zoo_policies, zoo_tasks
from ..reporting.plots import write_plots
from ..reporting.robust_plots import write_robust_plots
from ..reporting.tables import read_rows, render_markdown


@dataclass
class Result:
    task: str
    policy: str
    summaries: list[dict[str, Any]]
    series: np.ndarray  # main error of episode 0 over time
    times: np.ndarray
    wall_s: float
    frame: np.ndarray | None = None
    source: str | None = None  # a learned policy's checkpoint (path and step) it loaded
    seeds: list[int] | None = None  # the episodes' seeds, in summary order
    ended_early: list[bool] | None = None  # per episode: terminated before the horizon (None: none did)

    def early(self) -> np.ndarray:
        """Per episode whether it ended before the horizon (a termination, the task's failure)."""
        if self.ended_early is None:
            return np.zeros(len(self.summaries), bool)
        return np.asarray(self.ended_early, bool)


def evaluate(task: str, policy: str | Any, seeds: list[int], config: dict[str, Any] | None = None,
             render: bool = False, name: str | None = None) -> Result:
    """Run ``policy`` on ``len(seeds)`` episodes of ``task`` in one batch.

    ``policy`` is a spec string (see :func:`agents.policies.specs.make_batch_policy`) or a factory
    ``(public, num_envs) -> batched policy``.
    """
    task_cls = mrenvs.task_module(task).Task
    entry = mrenvs.task_entry(task)
    kwargs = dict(config if config is not None else entry.benchmark_config)
    if isinstance(policy, str) and "action_repeat" not in kwargs:
        from ..policies.zoo import trained_action_repeat

        repeat = trained_action_repeat(policy)  # a learned policy acts at its training period
        if repeat is not None:
            kwargs["action_repeat"] = repeat
    cfg = task_cls.Config.from_kwargs(**kwargs)
    sim = BatchedSim(task_cls, cfg, num_envs=len(seeds))
    public = public_info(sim.task)
    if isinstance(policy, str):
        pol = make_batch_policy(policy, public, len(seeds), seed=seeds[0])
    else:
        pol = policy(public, len(seeds))
        policy = name or getattr(pol, "name", "policy")
    main = entry.main_series
    start = time.perf_counter()
    try:
        # the main error of every env (its worst agent) at every step
        batch = run_episodes(sim, pol, list(seeds), record=lambda t: {main: t.metrics()[main].max(axis=1)})
    except ActionError as exc:  # name the policy and the time: a diverged one acts NaN
        raise ActionError(f"policy {policy!r} on {task} at t = {float(sim.task.t[0]):g} s: "
                          f"{exc}") from None
    wall = time.perf_counter() - start
    first = int(batch.lengths[0])  # episode 0's series: its start and every step before its last
    series, times = batch.trace[main][:first, 0], batch.trace["t"][:first, 0]
    frame = None
    if render:
        from mrenvs.faces.render import FrameRenderer

        frame = FrameRenderer(sim.task).rgb_array()
    return Result(task, policy, batch.summaries, series, times, wall, frame,
                  getattr(pol, "source", None), list(seeds), batch.ended_early.tolist())


def episode_interval(values: np.ndarray, seed: int = 0) -> tuple[float, float]:
    """95 % interval of the mean of one policy's episode ``values`` (its finite ones), the
    episodes its units (:func:`agents.reporting.statistics.mean_estimate` of one run); the value itself
    where fewer than two differ, ``nan`` where none is finite."""
    from ..reporting.statistics import mean_estimate

    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if len(values) < 2 or np.all(values == values[0]):
        return (float(values[0]), float(values[0])) if len(values) else (np.nan, np.nan)
    est = mean_estimate(values, seed=seed)
    return est.low, est.high


def metric_values(result: Result, key: str) -> np.ndarray:
    out = []
    for s in result.summaries:
        v = s.get(key)
        if isinstance(v, bool):
            v = float(v)
        out.append(np.nan if v is None else float(v))
    return np.array(out)


def scored_values(results: list[Result]) -> dict[tuple[str, str], dict[str, np.ndarray]]:
    """Per (task, policy) its episodes' main metrics scored by each metric's declared rule for
    an episode that ended early (:func:`mrenvs.core.metrics.failure_aware_scores`), within
    its comparison (:func:`agents.reporting.lineup.comparison_groups`: the task's headline
    rows, or the rows of one matched budget, each with the references; the comparison's worst
    value is what "worst" imputes). A reference policy is scored in the headline's."""
    from mrenvs.core.metrics import failure_aware_scores

    from ..policies.zoo import method_of
    from ..reporting.lineup import comparison_groups

    out: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    for task in dict.fromkeys(r.task for r in results):
        entry = mrenvs.task_entry(task)
        mine = {k: r for k, r in enumerate(results) if r.task == task}
        for members in comparison_groups(method_of(r.policy) for r in mine.values()).values():
            group = {k: r for k, r in mine.items() if method_of(r.policy) in members}
            for key in entry.main_metrics:
                raw = {k: metric_values(r, key) for k, r in group.items()}
                early = {k: r.early() for k, r in group.items()}
                scored = failure_aware_scores(entry.metric(key), raw, early)
                for k, r in group.items():
                    out.setdefault((task, r.policy), {}).setdefault(key, scored[k])
    return out


def tabulate(results: list[Result]) -> list[dict[str, Any]]:
    """One row per (task, policy, main metric): the mean over the policy's episodes of the
    failure-aware values (:func:`scored_values`) and its 95 % interval (the episodes its units),
    the episodes, the finite ones and those that ended early."""
    scored = scored_values(results)
    rows = []
    for r in results:
        for key in mrenvs.task_entry(r.task).main_metrics:
            vals = scored[(r.task, r.policy)][key]
            finite = vals[np.isfinite(vals)]
            lo, hi = episode_interval(vals)
            rows.append({
                "task": r.task, "policy": r.policy, "metric": key,
                "mean": float(finite.mean()) if len(finite) else np.nan,
                "ci_low": lo, "ci_high": hi, "episodes": len(vals), "finite": len(finite),
                "ended_early": int(r.early().sum()), "wall_s": round(r.wall_s, 2),
            })
    return rows


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """``rows`` (dicts with the same keys) as a CSV file, creating its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def checked_policies(p: Parser, text: str, tasks: list[str]) -> list[str]:
    """The comma-separated policy specs of ``--policies``, each checked against every task
    (a usage error naming it otherwise)."""
    policies = text.split(",")
    if "" in policies:
        p.error(f"--policies {text!r}: an empty policy name")
    for spec in policies:
        for task in tasks:
            try:
                check_policy(spec, task)
            except ValueError as exc:
                p.error(str(exc))
    return policies


def write_tables(rows: list[dict[str, Any]], out: Path) -> str:
    write_csv(rows, out / "benchmark.csv")
    text = render_markdown(rows)
    (out / "benchmark.md").write_text(
        "# Benchmark\n\nMean over episodes, 95 % bootstrap CI in brackets (the episodes resampled). "
        "An episode that ended early scores by its metric's declared rule (the worst value of "
        "the comparison, unless the metric is the failure flag itself).\n\n" + text)
    return text


def run(tasks: list[str], policies: list[str], episodes: int, seed: int, out: Path,
        plots: bool = True) -> tuple[list[Result], str]:
    """Evaluate every policy on every task; write the tables (``benchmark.*``: per policy;
    ``aggregate.*``: per method, over its seeds), ``episodes.csv`` and the pictures.

    A ``zoo:TASK/METHOD`` spec stands for every seed of that method in the zoo
    (:func:`agents.policies.zoo.expand`): each seed is evaluated as its own policy and the
    aggregate table pools them. Learned policies run with one torch thread, so the
    per-episode values are the same in every run on a machine (``tests/test_zoo.py``).
    """
    from ..policies.zoo import expand

    _single_thread_torch()
    seeds = [seed + k for k in range(episodes)]
    results = []
    for task in tasks:
        for spec in policies:
            for pol in expand(spec):
                r = evaluate(task, pol, seeds, render=plots and pol == "expert")
                results.append(r)
                loaded = f" (loaded {r.source})" if r.source else ""
                print(f"  {task:24s} {pol:16s} {episodes} episodes in {r.wall_s:6.1f} s{loaded}", flush=True)
    text = write_tables(tabulate(results), out)
    write_episodes(results, out / "episodes.csv")
    try:
        import rliable  # noqa: F401  (the aggregates' point estimates are rliable's)
    except ImportError:
        print("aggregate.md not written: the IQM and probability-of-improvement tables need rliable "
              "(pip install rliable)", flush=True)
    else:
        write_aggregate(results, out)
    if plots:
        write_plots(results, out, tabulate(results))  # agents.reporting.plots: whiskers from the table's CIs
        write_robust_plots({task: failure_method_scores(results, task)
                            for task in dict.fromkeys(r.task for r in results)}, out)
    return results, text


def _single_thread_torch() -> None:
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(1)


def write_episodes(results: list[Result], path: Path) -> Path:
    """Every episode's main metrics, one row per (policy, episode), the values written
    exactly (``repr`` of the float: a re-evaluation compares equal, not approximately)."""
    from ..policies.zoo import method_of

    path.parent.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in results for k in mrenvs.task_entry(r.task).main_metrics))
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["task", "policy", "method", "episode_seed", *keys, "ended_early"])
        for r in results:
            own = mrenvs.task_entry(r.task).main_metrics
            values = {k: metric_values(r, k) for k in own}
            early = r.early()
            for i, s in enumerate(r.seeds or range(len(r.summaries))):
                w.writerow([r.task, r.policy, method_of(r.policy), s,
                            *(repr(float(values[k][i])) if k in values else "" for k in keys),
                            int(early[i])])
    return path


def read_episodes(path: Path) -> list[dict[str, Any]]:
    """The rows of an ``episodes.csv`` (:func:`write_episodes`), metric values as floats."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    fixed = ("task", "policy", "method", "episode_seed", "ended_early")
    for r in rows:
        r["episode_seed"] = int(r["episode_seed"])
        if "ended_early" not in r:
            raise ValueError(f"{path}: no ended_early column (written before the failure-aware scoring); "
                             "regenerate it with python -m agents.evaluation.benchmark --from-zoo")
        r["ended_early"] = r["ended_early"] == "1"
        for k in list(r):
            if k not in fixed:
                r[k] = float(r[k]) if r[k] != "" else None
    return rows


def method_scores(results: list[Result], task: str) -> dict[str, dict[str, np.ndarray]]:
    """``{method: {metric: (runs, episodes)}}`` for ``task``, the raw summary values: a zoo
    method's seeds are its runs."""
    from ..policies.zoo import method_of

    out: dict[str, dict[str, list[np.ndarray]]] = {}
    for r in results:
        if r.task != task:
            continue
        per = out.setdefault(method_of(r.policy), {})
        for k in mrenvs.task_entry(task).main_metrics:
            per.setdefault(k, []).append(metric_values(r, k))
    return {m: {k: np.stack(v) for k, v in per.items()} for m, per in out.items()}


def method_ended_early(results: list[Result], task: str) -> dict[str, np.ndarray]:
    """``{method: (runs, episodes)}`` for ``task``: whether each episode ended early."""
    from ..policies.zoo import method_of

    out: dict[str, list[np.ndarray]] = {}
    for r in results:
        if r.task == task:
            out.setdefault(method_of(r.policy), []).append(r.early())
    return {m: np.stack(v) for m, v in out.items()}


def failure_method_scores(results: list[Result], task: str) -> dict[str, dict[str, np.ndarray]]:
    """:func:`method_scores` scored by each metric's declared rule for an early-ended episode,
    each method within its comparison (:func:`agents.reporting.statistics.failure_scored_by_comparison`)."""
    from ..reporting.statistics import failure_scored_by_comparison, merged_scores

    return merged_scores(failure_scored_by_comparison(task, method_scores(results, task),
                                                      method_ended_early(results, task)))


def write_aggregate(results: list[Result], out: Path) -> str:
    """``aggregate.csv`` (the headline rows), ``matched.csv`` (the rows at a matched budget, each
    budget its own comparison; only where the zoo holds such rows) and ``aggregate.md``: per
    method and metric the mean and IQM over seeds
    with 95 % hierarchical-bootstrap intervals (seeds, then episodes within each seed), the
    probability of improvement over the expert and each seed's values, of the failure-aware
    scores (:mod:`agents.reporting.statistics`)."""
    from ..reporting.lineup import HEADLINE
    from ..reporting.statistics import aggregate_rows, failure_scored_by_comparison, render_aggregate

    rows, matched, parts = [], [], []
    for task in dict.fromkeys(r.task for r in results):
        early = method_ended_early(results, task)
        for budget, scores in failure_scored_by_comparison(task, method_scores(results, task), early).items():
            task_rows = aggregate_rows(task, scores, {m: early[m] for m in scores})
            if budget == HEADLINE:
                rows += task_rows
                parts.append(f"### {task}\n\n" + render_aggregate(task_rows))
            else:
                matched += [{"budget": budget, **r} for r in task_rows]
                parts.append(f"### {task}, at a matched budget of {budget} agent-steps\n\n"
                             + render_aggregate(task_rows))
    out.mkdir(parents=True, exist_ok=True)
    for name, table in (("aggregate.csv", rows), ("matched.csv", matched)):
        if not table:
            (out / name).unlink(missing_ok=True)
            continue
        with open(out / name, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(table[0]))
            writer.writeheader()
            writer.writerows(table)
    text = "\n".join(parts)
    (out / "aggregate.md").write_text("# Aggregates over training seeds (each seed's episode mean)\n\n"
                                      + text)
    return text


def check_policy(spec: str, task: str) -> None:
    """Build ``spec`` for ``task`` once (a checkpoint is read, an expert's options applied), so a
    bad spec fails before any episode runs; raises ``ValueError`` naming the spec."""
    task_cls = mrenvs.task_module(task).Task
    cfg = task_cls.Config.from_kwargs(**mrenvs.task_entry(task).benchmark_config)
    public = public_info(BatchedSim(task_cls, cfg, num_envs=1).task)
    try:
        from ..policies.zoo import expand

        for one in expand(spec):  # every seed of a zoo:TASK/METHOD spec
            make_batch_policy(one, public, 1, seed=0)
    except (ValueError, TypeError, KeyError, OSError, AssertionError, zipfile.BadZipFile,
            pickle.UnpicklingError) as exc:  # a tensor file that is not plain weights, among others
        raise ValueError(f"--policies {spec} on {task}: {type(exc).__name__}: {exc}") from None


def run_from_zoo(tasks: list[str], out_root: Path, plots: bool = True, jobs: int = 1) -> None:
    """Regenerate ``out_root/<task>/`` (tables, episodes.csv, pictures) from the zoo alone, on
    docs/RESULTS.md's 20 seeded episodes, without training; ``jobs`` tasks at a time, each in
    its own process (a task's results do not depend on the others, so the files are the same)."""
    if jobs == 1 or len(tasks) == 1:
        for task in tasks:
            regenerate_task(task, out_root, plots)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn, not fork: the parent may hold torch's thread pools
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        for _ in pool.map(regenerate_task, tasks, [out_root] * len(tasks), [plots] * len(tasks)):
            pass


def results_from_episodes(folder: Path) -> list[Result]:
    """The results of one benchmark output ``folder`` read back from its ``episodes.csv`` (the
    main metrics, exact, and which episodes ended early) and ``benchmark.csv`` (the wall
    seconds, where it exists): enough to re-score it without running a policy (no time series
    and no frame)."""
    rows = read_episodes(folder / "episodes.csv")
    walls = {}
    if (folder / "benchmark.csv").exists():
        walls = {(r["task"], r["policy"]): r["wall_s"] for r in read_rows(folder / "benchmark.csv")}
    results = []
    for task, policy in dict.fromkeys((r["task"], r["policy"]) for r in rows):
        mine = [r for r in rows if r["task"] == task and r["policy"] == policy]
        keys = mrenvs.task_entry(task).main_metrics
        results.append(Result(task, policy, [{k: r[k] for k in keys} for r in mine], np.zeros(0),
                              np.zeros(0), walls.get((task, policy), float("nan")),
                              seeds=[r["episode_seed"] for r in mine],
                              ended_early=[r["ended_early"] for r in mine]))
    return results


def rescore(folder: Path, plots: bool = True) -> None:
    """Rewrite ``folder``'s tables (``benchmark.*``, ``aggregate.*``), bar charts, profiles and
    learning curves from its ``episodes.csv`` (:func:`results_from_episodes`), with the current
    statistics and failure rules; the time series and frame pictures are kept."""
    results = results_from_episodes(folder)
    write_tables(tabulate(results), folder)
    write_aggregate(results, folder)
    if plots:
        write_plots(results, folder, tabulate(results))
        write_robust_plots({task: failure_method_scores(results, task)
                            for task in dict.fromkeys(r.task for r in results)}, folder)


def regenerate_task(task: str, out_root: Path, plots: bool = True) -> None:
    """One task of :func:`run_from_zoo`."""
    print(f"{task}: {', '.join(zoo_policies(task))}", flush=True)
    run([task], zoo_policies(task), DOC_EPISODES, 0, out_root / task, plots)


def make_parser() -> Parser:
    """The benchmark's flags, each with its help and default."""
    p = Parser(prog=program("python -m agents.evaluation.benchmark"),
               description="Evaluate policies on the tasks' own metrics.")
    p.add_argument("--tasks", default="all", help="comma-separated task names, or 'all'")
    p.add_argument("--policies", default="expert,zero,random",
                   help="comma-separated: expert[:KEY=VALUE...], zero, random, ppo:RUN, sac:RUN, "
                        "recurrent_ppo:RUN (RUN a train.py run folder or one of its .zip checkpoints), "
                        "zoo:TASK/METHOD (every seed in zoo/) or zoo:TASK/METHOD/seed_K")
    p.add_argument("--episodes", type=positive_int, default=5, help="episodes per (task, policy)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="episode k uses seed + k")
    p.add_argument("--out", default="out/benchmark", help="folder for the tables and plots")
    p.add_argument("--no-plots", action="store_true", help="write the tables only")
    p.add_argument("--from-zoo", action="store_true",
                   help="regenerate docs/RESULTS.md's tables and plots from the trained policies in zoo/ "
                        f"(every task with a method of >= {MIN_SEEDS} seeds, or --tasks; {DOC_EPISODES} "
                        "episodes; --out default docs/results; then python -m agents.reporting.results_doc)")
    p.add_argument("--rescore", action="store_true",
                   help="re-score the episodes.csv of every zoo task under --out (default docs/results; or "
                        "--tasks) with the current statistics and failure rules, running no policy")
    p.add_argument("--jobs", type=positive_int, default=1,
                   help="with --from-zoo: tasks regenerated at a time, one process each")
    return p


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark from the command line; a bad task, policy, value or path ends it with
    one line on stderr and exit status 2 before anything is written."""
    p = make_parser()
    args = p.parse_args(argv)
    if args.from_zoo:
        main_from_zoo(p, args)
        return
    if args.rescore:
        root = Path("docs/results" if args.out == p.get_default("out") else args.out)
        tasks = zoo_tasks() if args.tasks == "all" else args.tasks.split(",")
        for task in tasks:
            if not (root / task / "episodes.csv").exists():
                p.error(f"--rescore: {root / task / 'episodes.csv'} does not exist")
        for task in tasks:
            rescore(root / task, not args.no_plots)
            print(f"re-scored {root / task}/")
        return
    if args.jobs != 1:
        p.error("--jobs: only with --from-zoo (a benchmark run is one batch per task and policy)")
    tasks = list(mrenvs.TASKS) if args.tasks == "all" else args.tasks.split(",")
    unknown = [t for t in tasks if t not in mrenvs.TASKS]
    if unknown or not tasks:
        p.error(f"--tasks: unknown task(s) {', '.join(map(repr, unknown)) or repr(args.tasks)}; "
                f"tasks are {', '.join(mrenvs.TASKS)} (or 'all')")
    policies = checked_policies(p, args.policies, tasks)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        p.error(f"--out {out}: exists and is not a folder")
    _, text = run(tasks, policies, args.episodes, args.seed, out, not args.no_plots)
    print()
    print(text)
    print(f"tables and plots in {out}/")


def main_from_zoo(p: Parser, args: Any) -> None:
    """``--from-zoo``: the zoo's tasks (or ``--tasks``) with docs/RESULTS.md's policies."""
    tasks = zoo_tasks() if args.tasks == "all" else args.tasks.split(",")
    if not tasks:
        p.error(f"--from-zoo: no task has a zoo method with >= {MIN_SEEDS} seeds")
    unknown = [t for t in tasks if t not in mrenvs.TASKS]
    if unknown:
        p.error(f"--tasks: unknown task(s) {', '.join(map(repr, unknown))}")
    if args.policies != p.get_default("policies"):
        p.error("--from-zoo picks the policies itself (docs/RESULTS.md's rows); drop --policies")
    out = Path("docs/results" if args.out == p.get_default("out") else args.out)
    for task in tasks:
        for spec in zoo_policies(task):
            try:
                check_policy(spec, task)
            except ValueError as exc:
                p.error(str(exc))
    run_from_zoo(tasks, out, not args.no_plots, args.jobs)
    print(f"tables and plots in {out}/<task>/; docs/RESULTS.md: python -m agents.reporting.results_doc")


if __name__ == "__main__":
    main()

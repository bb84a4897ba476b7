"""Expert-vs-learned benchmark: every policy on the same seeded episodes, the tasks' own metrics.

    python -m agents.benchmark --tasks all --policies expert,zero,random --episodes 5 --out out/bench

Each (task, policy) pair runs all its episodes as one batch of the batched
simulator (row ``i`` is exactly the single env reset with ``seed + i``). The
episode summaries come from the task's ``summary`` hook, the same code that fills
``infos[agent]["episode_summary"]`` (every face's summary key) for every policy. Writes, under ``--out``:
``benchmark.md`` and ``benchmark.csv`` (mean and 95 % bootstrap confidence
interval per metric), ``<task>_bars.png`` (main metrics per policy),
``<task>_timeseries.png`` (the main error over time, first episode of each
policy) and ``<task>_expert_frame.png`` (a rendered frame of the expert run).

Policies: ``expert`` (the paper's controller, ``baselines.make_expert_core``),
``zero`` (all-zero normalised actions), ``random`` (uniform, seeded), and learned
checkpoints ``ppo:PATH`` / ``sac:PATH`` (see :mod:`agents.policies`).
"""

from __future__ import annotations

import csv
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs
from mrenvs.core.parallel import public_info
from mrenvs.core.sim import BatchedSim

from .argparsing import Parser, non_negative_int, positive_int, program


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


class ZeroBatch:
    def __init__(self, public, num_envs: int):
        self.shape = (num_envs, len(public.agents), public.act_high.shape[0])

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(self.shape)


class RandomBatch:
    def __init__(self, public, num_envs: int, seed: int = 0):
        self.shape = (num_envs, len(public.agents), public.act_high.shape[0])
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, self.shape)


def make_batch_policy(spec: str, public, num_envs: int, seed: int) -> Any:
    """A batched policy ``act(obs (E, N, obs_dim)) -> (E, N, act_dim)`` from its spec."""
    if spec == "zero":
        return ZeroBatch(public, num_envs)
    if spec == "random":
        return RandomBatch(public, num_envs, seed)
    if spec.startswith("expert"):
        from baselines import make_expert_core

        options = dict(kv.split("=", 1) for kv in spec.split(":")[1:]) if ":" in spec else {}
        return make_expert_core(public, None, num_envs, **{k: _literal(v) for k, v in options.items()})
    if ":" in spec:
        from .policies import load_batch_policy

        return load_batch_policy(spec, public, num_envs)
    raise ValueError(f"unknown policy {spec!r}; use expert, zero, random, ppo:PATH or sac:PATH")


def _literal(text: str) -> Any:
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def evaluate(task: str, policy: str | Any, seeds: list[int], config: dict[str, Any] | None = None,
             render: bool = False, name: str | None = None) -> Result:
    """Run ``policy`` on ``len(seeds)`` episodes of ``task`` in one batch.

    ``policy`` is a spec string (see :func:`make_batch_policy`) or a factory
    ``(public, num_envs) -> batched policy``.
    """
    task_cls = mrenvs.task_module(task).Task
    entry = mrenvs.task_entry(task)
    cfg = task_cls.Config.from_kwargs(**(config if config is not None else entry.benchmark_config))
    sim = BatchedSim(task_cls, cfg, num_envs=len(seeds))
    public = public_info(sim.task)
    if isinstance(policy, str):
        pol = make_batch_policy(policy, public, len(seeds), seed=seeds[0])
    else:
        pol = policy(public, len(seeds))
        policy = name or getattr(pol, "name", "policy")
    start = time.perf_counter()
    obs = sim.reset(seed=list(seeds))
    summaries: list[dict[str, Any] | None] = [None] * len(seeds)
    main = entry.main_series
    series, times = [sim.task.metrics()[main][0].max()], [0.0]
    with np.errstate(all="ignore"):  # finished envs keep stepping until the batch is done
        while any(s is None for s in summaries):
            obs, _, term, trunc = sim.step(np.asarray(pol.act(obs), dtype=np.float64))
            done = term.any(axis=1) | trunc.all(axis=1)
            for e in np.flatnonzero(done):
                if summaries[e] is None:
                    summaries[e] = sim.task.summary(int(e))
            if summaries[0] is None:
                series.append(sim.task.metrics()[main][0].max())
                times.append(float(sim.task.t[0]))
    wall = time.perf_counter() - start
    frame = None
    if render:
        from mrenvs.core.render import FrameRenderer

        frame = FrameRenderer(sim.task).rgb_array()
    return Result(task, policy, summaries, np.array(series), np.array(times), wall, frame,
                  getattr(pol, "source", None))


def bootstrap_ci(values: np.ndarray, seed: int = 0) -> tuple[float, float]:
    """95 % percentile bootstrap interval of the mean (``nan`` for fewer than 2 values)."""
    values = values[np.isfinite(values)]
    if len(values) < 2 or np.all(values == values[0]):
        return (float(values[0]), float(values[0])) if len(values) else (np.nan, np.nan)
    from scipy.stats import bootstrap

    res = bootstrap((values,), np.mean, n_resamples=2000, confidence_level=0.95,
                    method="percentile", rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def metric_values(result: Result, key: str) -> np.ndarray:
    out = []
    for s in result.summaries:
        v = s.get(key)
        if isinstance(v, bool):
            v = float(v)
        out.append(np.nan if v is None else float(v))
    return np.array(out)


def tabulate(results: list[Result]) -> list[dict[str, Any]]:
    rows = []
    for r in results:
        for key in mrenvs.task_entry(r.task).main_metrics:
            vals = metric_values(r, key)
            finite = vals[np.isfinite(vals)]
            lo, hi = bootstrap_ci(vals)
            rows.append({
                "task": r.task, "policy": r.policy, "metric": key,
                "mean": float(finite.mean()) if len(finite) else np.nan,
                "ci_low": lo, "ci_high": hi, "episodes": len(vals), "finite": len(finite),
                "wall_s": round(r.wall_s, 2),
            })
    return rows


def write_tables(rows: list[dict[str, Any]], out: Path) -> str:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "benchmark.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    text = render_markdown(rows)
    (out / "benchmark.md").write_text(
        "# Benchmark\n\nMean over episodes, 95 % bootstrap CI in brackets.\n\n" + text)
    return text


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``benchmark.csv`` (as :func:`tabulate` made them)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for key in ("mean", "ci_low", "ci_high", "wall_s"):
            r[key] = float(r[key])
        r["episodes"], r["finite"] = int(r["episodes"]), int(r["finite"])
    return rows


def versus_expert(mean: float, expert: float) -> str:
    """How far a policy's main metric is from the expert's: a ratio, or a difference when
    the expert's value is 0 (a failure rate, a safety cost)."""
    if not (np.isfinite(mean) and np.isfinite(expert)):
        return "n/a"
    if expert == 0:
        return f"{mean - expert:+.3g}"
    return f"{mean / expert:.3g}x"


def render_markdown(rows: list[dict[str, Any]]) -> str:
    """One table per task: mean [95 % CI] per main metric, the first main metric relative
    to the expert's (a ratio, or a difference where the expert's is 0), wall seconds."""
    lines = []
    for task in dict.fromkeys(r["task"] for r in rows):
        metrics = list(dict.fromkeys(r["metric"] for r in rows if r["task"] == task))
        policies = list(dict.fromkeys(r["policy"] for r in rows if r["task"] == task))

        def row(pol: str, metric: str) -> dict[str, Any]:
            return next(x for x in rows if x["task"] == task and x["policy"] == pol and x["metric"] == metric)
        expert = "expert" if "expert" in policies else None
        lines += [f"### {task}", "",
                  "| policy | " + " | ".join(metrics) + (f" | {metrics[0]} vs expert" if expert else "")
                  + " | wall s |",
                  "|---|" + "---|" * (len(metrics) + 1 + bool(expert))]
        for pol in policies:
            cells = []
            for m in metrics:
                r = row(pol, m)
                cell = f"{r['mean']:.4g}"
                if np.isfinite(r["ci_low"]) and r["ci_low"] != r["ci_high"]:
                    cell += f" [{r['ci_low']:.3g}, {r['ci_high']:.3g}]"
                if r["finite"] < r["episodes"]:
                    cell += f" ({r['finite']}/{r['episodes']} finite)"
                cells.append(cell)
            if expert:
                cells.append("—" if pol == expert else
                             versus_expert(row(pol, metrics[0])["mean"], row(expert, metrics[0])["mean"]))
            lines.append(f"| {pol} | " + " | ".join(cells) + f" | {row(pol, metrics[0])['wall_s']} |")
        lines.append("")
    return "\n".join(lines)


def write_plots(results: list[Result], out: Path) -> list[Path]:
    from mrenvs.plotting import color, figure_page

    paths = []
    for task in dict.fromkeys(r.task for r in results):
        entry = mrenvs.task_entry(task)
        rs = [r for r in results if r.task == task]

        def bars(key):
            def panel(ax):
                means = [np.nanmean(metric_values(r, key)) for r in rs]
                ax.bar(range(len(rs)), means, color=[color(k) for k in range(len(rs))])
                ax.set_xticks(range(len(rs)), [r.policy for r in rs], fontsize=7, rotation=20)
                ax.set_title(key, fontsize=9)
                ax.set_yscale("symlog", linthresh=1e-3)
            return panel

        def timeseries(ax):
            for k, r in enumerate(rs):
                ax.plot(r.times, r.series, color=color(k), lw=1, label=r.policy)
            ax.set_yscale("log")
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"max over agents of {entry.main_series}")
            ax.legend(fontsize=7)
            ax.set_title(f"{task}: episode 0")

        paths.append(figure_page([bars(k) for k in entry.main_metrics], out / f"{task}_bars.png",
                                 ncols=min(3, len(entry.main_metrics)), panel_size=(3.6, 3.0)))
        paths.append(figure_page([timeseries], out / f"{task}_timeseries.png", ncols=1,
                                 panel_size=(7.0, 4.0)))
        frame = next((r.frame for r in rs if r.frame is not None), None)
        if frame is not None:
            import imageio.v2 as imageio

            imageio.imwrite(out / f"{task}_expert_frame.png", frame)
            paths.append(out / f"{task}_expert_frame.png")
    return paths


def run(tasks: list[str], policies: list[str], episodes: int, seed: int, out: Path,
        plots: bool = True) -> tuple[list[Result], str]:
    seeds = [seed + k for k in range(episodes)]
    results = []
    for task in tasks:
        for pol in policies:
            r = evaluate(task, pol, seeds, render=plots and pol == "expert")
            results.append(r)
            loaded = f" (loaded {r.source})" if r.source else ""
            print(f"  {task:24s} {pol:16s} {episodes} episodes in {r.wall_s:6.1f} s{loaded}", flush=True)
    text = write_tables(tabulate(results), out)
    if plots:
        write_plots(results, out)
    return results, text


def check_policy(spec: str, task: str) -> None:
    """Build ``spec`` for ``task`` once (a checkpoint is read, an expert's options applied), so a
    bad spec fails before any episode runs; raises ``ValueError`` naming the spec."""
    task_cls = mrenvs.task_module(task).Task
    cfg = task_cls.Config.from_kwargs(**mrenvs.task_entry(task).benchmark_config)
    public = public_info(BatchedSim(task_cls, cfg, num_envs=1).task)
    try:
        make_batch_policy(spec, public, 1, seed=0)
    except (ValueError, TypeError, KeyError, OSError, AssertionError, zipfile.BadZipFile) as exc:
        raise ValueError(f"--policies {spec} on {task}: {type(exc).__name__}: {exc}") from None


def make_parser() -> Parser:
    """The benchmark's flags, each with its help and default."""
    p = Parser(prog=program("python -m agents.benchmark"),
               description="Evaluate policies on the tasks' own metrics.")
    p.add_argument("--tasks", default="all", help="comma-separated task names, or 'all'")
    p.add_argument("--policies", default="expert,zero,random",
                   help="comma-separated: expert[:KEY=VALUE...], zero, random, ppo:RUN, sac:RUN "
                        "(RUN a train.py run folder or one of its .zip checkpoints)")
    p.add_argument("--episodes", type=positive_int, default=5, help="episodes per (task, policy)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="episode k uses seed + k")
    p.add_argument("--out", default="out/benchmark", help="folder for the tables and plots")
    p.add_argument("--no-plots", action="store_true", help="write the tables only")
    return p


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark from the command line; a bad task, policy, value or path ends it with
    one line on stderr and exit status 2 before anything is written."""
    p = make_parser()
    args = p.parse_args(argv)
    tasks = list(mrenvs.TASKS) if args.tasks == "all" else args.tasks.split(",")
    unknown = [t for t in tasks if t not in mrenvs.TASKS]
    if unknown or not tasks:
        p.error(f"--tasks: unknown task(s) {', '.join(map(repr, unknown)) or repr(args.tasks)}; "
                f"tasks are {', '.join(mrenvs.TASKS)} (or 'all')")
    policies = args.policies.split(",")
    if "" in policies:
        p.error(f"--policies {args.policies!r}: an empty policy name")
    for spec in policies:
        for task in tasks:
            try:
                check_policy(spec, task)
            except ValueError as exc:
                p.error(str(exc))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        p.error(f"--out {out}: exists and is not a folder")
    _, text = run(tasks, policies, args.episodes, args.seed, out, not args.no_plots)
    print()
    print(text)
    print(f"tables and plots in {out}/")


if __name__ == "__main__":
    main()

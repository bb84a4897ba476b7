"""The stress benchmark: every policy on every stress condition, on the same seeded episodes.

    python -m agents.evaluation.stress --tasks all --policies expert,zoo,zero,random --episodes 8 \\
        --out out/stress

For each task, the nominal configuration (the benchmark's, :func:`mrenvs.stress.nominal_config`)
and every condition of :func:`mrenvs.stress.conditions` at every severity run all the policies
in one batch of the batched simulator: each policy (each seed of a zoo method) drives its own
block of ``E`` rows, row ``i`` of a block being the single env reset with ``seed + i`` (rows
are exact copies of single envs, tests/test_vector.py), so every policy meets exactly the same
episodes, in every condition. ``zoo`` is every zoo method of the task, ``zoo:TASK/METHOD``
every seed of one (:func:`task_policies`); a method's cells pool its seeds' episodes
(``--spread-seeds``: the seeds share the ``E`` episodes; ``--zoo-seeds K``: the first K seeds).
Learned policies run with one torch thread and act at the ``action_repeat`` they were trained
with (:func:`interface_groups`); one expert core serves the expert and every residual policy.
An episode is scored by :func:`mrenvs.stress.score` (a summary metric, its unit and direction the
task's ``Metric`` declaration, and a failure rule; a terminated episode or a non-finite metric
fails too); an episode that ended early scores the metric by its declared rule (the task's
``TaskEntry.metrics``: the cell's worst value, or left out where the metric is reported
conditional on success), so that no policy's mean improves by failing sooner.

Writes under ``--out``: ``stress.csv`` (one row per task, policy, condition and severity:
the mean over seeds of each seed's episode mean with its 95 % interval (the hierarchical
seed-then-episode bootstrap; the episodes are the unit of a policy without seeds), each seed's
mean, the failure rate, the fraction that ended early, the fraction of messages lost, the mean
relative to the policy's nominal mean), ``stress.md`` (a table per task), and per task, under
``--pictures`` (default ``--out``), ``stress_<task>_heatmap.png`` (policy x condition, log10 of
the mean over the policy's nominal mean) and ``stress_<task>_degradation.png`` (each policy's
relative score over each condition's severities, with its interval). ``--doc FILE`` also
writes a page per task, ``--out/<task>.md`` (its summary, every cell, its pictures and its
conditions), and replaces the part of FILE between the ``<!-- stress-tables -->`` and
``<!-- /stress-tables -->`` lines with the answer: per task where each policy breaks and how it
compares with the expert (:mod:`agents.reporting.stress_summary`), linking the task pages
(docs/STRESS.md is made so); ``--from-csv`` redraws all of it from ``--out/stress.csv`` without
running anything, ``--merge`` reruns the tasks of ``--tasks`` and keeps the other tasks' rows.
The documentation's run::

    NPY_DISABLE_CPU_FEATURES="AVX512_ICL AVX512_SPR X86_V4" OMP_NUM_THREADS=1 \\
        python -m agents.evaluation.stress --tasks all --policies expert,variants,zoo,zero,random \\
        --episodes 8 --out docs/stress --pictures docs/img --doc docs/STRESS.md

Policies are the specs of :mod:`agents.evaluation.benchmark` (``expert[:KEY=VALUE...]``, ``zero``,
``random``, ``ppo:RUN``, ``sac:RUN``, ``recurrent_ppo:RUN``, ``zoo:TASK/METHOD[/seed_K]``) and
``zoo``. The episode summaries' ``messages_sent`` / ``messages_lost`` give the fraction lost.
"""

from __future__ import annotations

import csv
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs
import mrenvs.stress as stress
from baselines import make_expert_core
from mrenvs.core.episodes import run_episodes
from mrenvs.core.sim import BatchedSim
from mrenvs.faces.parallel import public_info

from ..argparsing import Parser, non_negative_int, positive_int, program
from ..policies.specs import make_batch_policy
from ..policies.zoo import PREFIX, expand, trained_action_repeat
from ..policies.zoo import methods as zoo_methods
from ..reporting.lineup import EXTRA_EXPERTS, HEADLINE, matched_budget
from ..reporting.stress_summary import answer_lines, short_name, task_summary
from .benchmark import _single_thread_torch, check_policy, episode_interval, write_csv

TABLE_START, TABLE_END = "<!-- stress-tables -->", "<!-- /stress-tables -->"


@dataclass
class Episode:
    """One scored episode: the score's metric, whether it failed, messages lost and sent."""

    metric: float
    failed: bool
    lost: int = 0
    sent: int = 0
    ended_early: bool = False  # terminated before the horizon (the task's own failure)


def score_episode(task_name: str, summary: dict[str, Any], terminated: bool) -> Episode:
    """An episode's score (:func:`mrenvs.stress.score`) and its message counts (the summary's
    ``messages_lost`` / ``messages_sent``, which the simulator's message channel adds,
    :mod:`mrenvs.core.channels`; 0 without ``message_loss``)."""
    score = stress.score(task_name)
    value = summary.get(score.metric)
    metric = float("nan") if value is None else float(value)
    failed = bool(terminated or not np.isfinite(metric) or score.failure(summary))
    return Episode(metric, failed, int(summary.get("messages_lost", 0)), int(summary.get("messages_sent", 0)),
                   bool(terminated))


def failure_aware(task: str, episodes: dict[str, list[Episode]]) -> dict[str, np.ndarray]:
    """Each row's score values by the score metric's declared rule for an early-ended episode
    (:func:`mrenvs.core.metrics.failure_aware_scores`), the rows of one cell (every policy
    under the same condition and severity) being the comparison."""
    from mrenvs.core.metrics import failure_aware_scores

    info = mrenvs.task_entry(task).metric(stress.score(task).metric)
    values = {p: np.array([e.metric for e in eps], float) for p, eps in episodes.items()}
    return failure_aware_scores(info, values, {p: np.array([e.ended_early for e in eps], bool)
                                               for p, eps in episodes.items()})


def task_policies(specs: list[str], task: str, max_seeds: int | None = None) -> list[tuple[str, list[str]]]:
    """The rows of ``task`` for the ``--policies`` specs: ``(row name, member specs)``.

    ``variants`` stands for the expert's variants that docs/RESULTS.md benchmarks beside it
    (:data:`agents.reporting.lineup.EXTRA_EXPERTS`; none for most tasks), ``zoo`` for every zoo
    method of the task at the headline budget (none for a task without a zoo; the methods of the
    matched-budget table are named one by one), a
    ``zoo:TASK/METHOD`` for every seed of it (:func:`agents.policies.zoo.expand`; ``max_seeds``: its first
    that many), and both run only on their own task; any other spec is its own single member. A
    row's members each drive their own block of rows, and the row pools their episodes."""
    rows: list[tuple[str, list[str]]] = []
    for spec in specs:
        if spec == "variants":
            rows += [(v, [v]) for v in EXTRA_EXPERTS.get(task, [])]
        elif spec == "zoo":
            rows += [(f"{PREFIX}{task}/{m}", expand(f"{PREFIX}{task}/{m}")[:max_seeds])
                     for m in zoo_methods(task) if matched_budget(f"{PREFIX}{task}/{m}") == HEADLINE]
        elif spec.startswith(PREFIX):
            if spec[len(PREFIX):].split("/", 1)[0] == task:
                rows.append((spec, expand(spec)[:max_seeds]))
        else:
            rows.append((spec, [spec]))
    return rows


def member_episodes(n_members: int, seeds: list[int], spread: bool) -> list[list[int]]:
    """The episode seeds each member of a row drives: all of ``seeds`` each, or with ``spread``
    episode ``i`` by member ``i mod n_members`` only (the row then has ``len(seeds)`` episodes;
    a member beyond the episodes drives none)."""
    if not spread:
        return [list(seeds) for _ in range(n_members)]
    return [list(seeds[k::n_members]) for k in range(n_members)]


class SeedBlocks:
    """The members of one row (a zoo method's seeds, or a single policy), member ``k`` acting on
    its own consecutive block of ``sizes[k]`` envs of the row's rows.

    ``needs_expert``: the row acts on the plain expert's actions (the ``expert`` row itself, or
    residual members). :func:`run_cell` computes those for every such row of the batch with one
    expert core, one call a step rather than one per row and seed (the expert is the slowest
    part of a residual policy's step): the expert acts env by env, so each block gets exactly
    what its own expert would give (tests/test_stress.py)."""

    def __init__(self, specs: list[str], public: Any, sizes: list[int], seed: int) -> None:
        from ..policies.sb3_policy import LearnedBatchPolicy

        self.edges = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.plain_expert = specs == ["expert"]
        self.members = [] if self.plain_expert else [
            make_batch_policy(s, public, k, seed=seed) for s, k in zip(specs, sizes)]
        self.needs_expert = self.plain_expert or all(
            isinstance(m, LearnedBatchPolicy) and m.expert is not None for m in self.members)

    def act(self, obs: np.ndarray, expert: np.ndarray | None = None) -> np.ndarray:
        """The row's actions; ``expert``: the plain expert's actions on ``obs`` (``needs_expert``)."""
        if self.plain_expert:
            return expert
        blocks = [slice(a, b) for a, b in zip(self.edges[:-1], self.edges[1:])]
        if expert is None:
            return np.concatenate([np.asarray(m.act(obs[b]), dtype=np.float64)
                                   for b, m in zip(blocks, self.members)])
        return np.concatenate([m.act(obs[b], expert[b]) for b, m in zip(blocks, self.members)])


def run_cell(task: str, kwargs: dict[str, Any], policies: list[tuple[str, list[str]]], seeds: list[int],
             spread: bool = False) -> tuple[dict[str, list[Episode]], float]:
    """Every policy row (:func:`task_policies`) on the episodes ``seeds`` of ``task`` configured by
    ``kwargs``, in one batch: each member of a row on its own block of envs, the episodes
    :func:`member_episodes` gives it (all of ``seeds``; with ``spread`` a share of them).

    Returns the scored episodes per row (its members' blocks in order) and the wall time (s)."""
    task_cls = mrenvs.task_module(task).Task
    cfg = task_cls.Config.from_kwargs(**kwargs)
    plan = [[e for e in member_episodes(len(members), seeds, spread) if e] for _, members in policies]
    env_seeds = [s for row in plan for block in row for s in block]
    sim = BatchedSim(task_cls, cfg, num_envs=len(env_seeds))
    public = public_info(sim.task)
    batch = [SeedBlocks(members[:len(row)], public, [len(b) for b in row], seed=seeds[0])
             for (_, members), row in zip(policies, plan)]
    edges = np.concatenate([[0], np.cumsum([sum(map(len, row)) for row in plan])]).astype(int)
    rows = [slice(edges[j], edges[j + 1]) for j in range(len(batch))]
    # the envs whose rows act on the plain expert's actions, and the one expert core for them
    pooled = np.concatenate([np.arange(len(env_seeds))[r] for r, p in zip(rows, batch) if p.needs_expert]
                            + [np.zeros(0, int)])
    core = make_expert_core(public, None, len(pooled)) if len(pooled) else None
    expert = np.zeros((len(env_seeds), len(public.agents), public.act_high.shape[0]))

    def act(obs: np.ndarray) -> np.ndarray:
        if core is not None:
            expert[pooled] = np.asarray(core.act(obs[pooled]), dtype=np.float64)
        return np.concatenate([p.act(obs[r], expert[r] if p.needs_expert else None)
                               for r, p in zip(rows, batch)])

    start = time.perf_counter()
    ran = run_episodes(sim, act, env_seeds)
    wall = time.perf_counter() - start
    episodes = [score_episode(task, s, bool(early)) for s, early in zip(ran.summaries, ran.ended_early)]
    return {name: episodes[r] for r, (name, _) in zip(rows, policies)}, wall


def seed_matrix(values: np.ndarray, seeds: int) -> np.ndarray:
    """A row's episode ``values`` as (seeds, episodes), member ``k``'s block being row ``k``
    (:func:`run_cell` puts the members' blocks in order); one row where the members drove
    unequal shares of the episodes (``--spread-seeds`` with episodes not a multiple of the
    seeds), the episodes then being the unit."""
    values = np.asarray(values, float)
    if seeds > 1 and len(values) % seeds == 0:
        return values.reshape(seeds, -1)
    return values[None, :]


def summarise(task: str, policy: str, name: str, family: str, severity: Any, label: str,
              episodes: list[Episode], wall: float, seeds: int = 1, distinct: int | None = None,
              values: np.ndarray | None = None) -> dict[str, Any]:
    """One row of ``stress.csv`` (``normalised`` is filled in by :func:`normalise`): the
    ``seeds`` members' ``episodes`` (``episodes`` = seeds x ``distinct`` seeded episodes, or
    ``distinct`` where the seeds share them, ``--spread-seeds``); ``values``: their
    failure-aware scores (:func:`failure_aware`; the raw metric without).

    ``mean`` is the mean over seeds of each seed's episode mean and its interval the
    hierarchical seed-then-episode bootstrap's (:func:`agents.reporting.statistics.mean_estimate`:
    the training seed is the unit; a policy without seeds, or one seed, has its episodes as
    the unit); ``seed_means`` lists each seed's mean. A metric reported conditional on success
    averages the episodes that ran to the horizon (``nan`` where none did)."""
    from ..reporting.statistics import mean_estimate, per_seed

    values = np.array([e.metric for e in episodes]) if values is None else np.asarray(values, float)
    matrix = seed_matrix(values, seeds)
    if not np.any(np.isfinite(values)):
        mean, lo, hi = np.nan, np.nan, np.nan
    elif matrix.shape[0] == 1:
        mean, (lo, hi) = float(np.nanmean(values)), episode_interval(values)
    else:
        est = mean_estimate(matrix)
        mean, lo, hi = est.value, est.low, est.high
    sent = sum(e.sent for e in episodes)
    return {"task": task, "policy": policy, "condition": name, "family": family,
            "severity": "" if severity is None else severity, "label": label,
            "metric": stress.score(task).metric, "mean": mean,
            "ci_low": lo, "ci_high": hi, "failure_rate": float(np.mean([e.failed for e in episodes])),
            "ended_early": float(np.mean([e.ended_early for e in episodes])),
            "lost_fraction": sum(e.lost for e in episodes) / sent if sent else np.nan,
            "episodes": len(episodes), "seeds": seeds,
            "distinct_episodes": len(episodes) if distinct is None else distinct,
            "seed_means": ";".join(f"{v:.6g}" for v in per_seed(matrix)) if matrix.shape[0] > 1 else "",
            "normalised": np.nan, "wall_s": round(wall, 2)}


def normalise(rows: list[dict[str, Any]]) -> None:
    """``normalised = mean / (the same policy's nominal mean)`` for every row, in place."""
    nominal = {(r["task"], r["policy"]): r["mean"] for r in rows if r["condition"] == "nominal"}
    for r in rows:
        ref = nominal.get((r["task"], r["policy"]), np.nan)
        r["normalised"] = r["mean"] / ref if np.isfinite(ref) and ref > 0 else np.nan


def interface_groups(rows: list[tuple[str, list[str]]]) -> dict[int | None, list[tuple[str, list[str]]]]:
    """The rows grouped by the ``action_repeat`` their policies were trained with: a learned
    policy acts at its training's control rate (delayed_sync's zoo decides every 10 control
    periods), so each group runs in its own batch with that key added to the cell's
    configuration (``None``: the cell's own). ``ValueError`` for a row whose seeds differ."""
    groups: dict[int | None, list[tuple[str, list[str]]]] = {}
    for name, members in rows:
        repeats = {trained_action_repeat(m) for m in members}
        if len(repeats) > 1:
            raise ValueError(f"{name}: its seeds were trained with different action_repeat {sorted(repeats)}")
        groups.setdefault(repeats.pop(), []).append((name, members))
    return groups


def run_task(task: str, policies: list[str], seeds: list[int], names: list[str] | None = None,
             log: Any = print, max_cycles: int | None = None, spread: bool = False,
             max_seeds: int | None = None) -> list[dict[str, Any]]:
    """The rows of ``task``: its nominal configuration, then every condition at every severity
    (``policies``: the ``--policies`` specs, :func:`task_policies` with ``max_seeds``;
    ``max_cycles``: every episode that many steps, for quick checks; ``spread``:
    :func:`member_episodes`)."""
    rows_of = task_policies(policies, task, max_seeds)
    cells: list[tuple[str, str, Any, str, dict[str, Any]]] = [
        ("nominal", "nominal", None, "nominal", stress.nominal_config(task))]
    for c in stress.conditions(task):
        if names is None or c.name in names:
            cells += [(c.name, c.family, s, c.label(s), stress.config(task, c.name, s)) for s in c.severities]
    rows = []
    for name, family, severity, label, kwargs in cells:
        if max_cycles is not None:
            kwargs = {**kwargs, "max_cycles": max_cycles}
        episodes, wall = {}, 0.0
        for repeat, group in interface_groups(rows_of).items():
            extra = {} if repeat is None or "action_repeat" in kwargs else {"action_repeat": repeat}
            got, took = run_cell(task, {**kwargs, **extra}, group, seeds, spread)
            episodes.update(got)
            wall += took
        scored = failure_aware(task, episodes)
        rows += [summarise(task, p, name, family, severity, label, episodes[p], wall,
                           min(len(members), len(seeds)) if spread else len(members), len(seeds),
                           values=scored[p])
                 for p, members in rows_of]
        log(f"  {task:22s} {label:32s} {wall:6.1f} s")
    normalise(rows)
    return rows


# ---- tables and pictures --------------------------------------------------------------
def _cell(r: dict[str, Any]) -> str:
    if not np.isfinite(r["mean"]):
        text = "n/a"
    else:
        text = f"{r['mean']:.3g}"
        if np.isfinite(r["ci_low"]) and r["ci_low"] != r["ci_high"]:
            text += f" [{r['ci_low']:.2g}, {r['ci_high']:.2g}]"
    if r["failure_rate"] > 0:
        text += f" **{100 * r['failure_rate']:.0f} % failed**"
    return text


def render_markdown(rows: list[dict[str, Any]]) -> str:
    """A table per task: one line per condition and severity, one column per policy (mean [95 %
    CI] of the score's metric, failure rate), and the mean relative to the policy's nominal."""
    lines = []
    for task in dict.fromkeys(r["task"] for r in rows):
        mine = [r for r in rows if r["task"] == task]
        policies = list(dict.fromkeys(r["policy"] for r in mine))
        labels = list(dict.fromkeys(r["label"] for r in mine))
        score = stress.score(task)
        head = {p: next(r for r in mine if r["policy"] == p) for p in policies}
        seeds = {p: int(head[p].get("seeds", 1)) for p in policies}
        episodes = int(head[policies[0]].get("distinct_episodes", head[policies[0]]["episodes"]))
        pooled_text = ""
        zoo_rows = [p for p in policies if p.startswith(PREFIX)]
        if zoo_rows:
            counts = ", ".join(f"`{short_name(p)}` {seeds[p]}" for p in zoo_rows)
            pooled_text = (f" `zoo:` columns: the zoo's trained policies, the first seeds of each method "
                           f"in seed order ({counts})")
            if any(seeds[p] > 1 for p in zoo_rows):
                spread = any(head[p]["episodes"] < seeds[p] * episodes for p in zoo_rows)
                pooled_text += (f"; the seeds share the {episodes} episodes (episode i driven by seed i mod "
                                "seeds)" if spread else f"; every seed on the same {episodes} seeded "
                                "episodes, a cell pools seeds x episodes")
            pooled_text += "."
        lines += [f"### {task}", "", f"Score: `{score.metric}`, {score.description}. Cells: mean "
                  "[95 % CI] over the episodes, the failure rate where any failed, and (x N) the mean "
                  f"relative to the same policy's nominal mean.{pooled_text}", "",
                  "| condition | family | " + " | ".join(map(short_name, policies)) + " | lost |",
                  "|---|---|" + "---|" * (len(policies) + 1)]
        for label in labels:
            cells = {r["policy"]: r for r in mine if r["label"] == label}
            first = cells[policies[0]]
            out = []
            for p in policies:
                r = cells[p]
                rel = f" (x {r['normalised']:.3g})" \
                    if np.isfinite(r["normalised"]) and label != "nominal" else ""
                out.append(_cell(r) + rel)
            lost = first["lost_fraction"]
            lost_text = f"{100 * np.nanmean([cells[p]['lost_fraction'] for p in policies]):.0f} %" \
                if np.isfinite(lost) else ""
            lines.append(f"| {label} | {first['family']} | " + " | ".join(out) + f" | {lost_text} |")
        wall = sum(r["wall_s"] for r in mine if r["policy"] == policies[0])
        members = sum(seeds.values())
        counted = f"{len(policies)} policies" + (
            f" ({members} with the zoo's seeds)" if members > len(policies) else "")
        lines += ["", f"{len(labels)} configurations x {episodes} episodes x {counted} in {wall:.0f} s.", ""]
    return "\n".join(lines)


def render_conditions(tasks: list[str]) -> str:
    """The registry as Markdown: per task, every condition with its family, severities and meaning."""
    lines = [f"Registry version {stress.VERSION}.", ""]
    for task in tasks:
        lines += [f"#### {task}", "", "| condition | family | severities | what it does |",
                  "|---|---|---|---|"]
        for c in stress.conditions(task):
            sev = ", ".join(c.label(s).split("=", 1)[1] for s in c.severities)
            nominal = "" if c.nominal is None else f" (nominal {c.nominal})"
            lines.append(f"| `{c.name}` | {c.family} | {sev}{nominal} | {c.description} |")
        lines.append("")
    return "\n".join(lines)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``stress.csv``, numbers as numbers (severities too, where they are)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for key in ("mean", "ci_low", "ci_high", "failure_rate", "ended_early", "lost_fraction", "normalised",
                    "wall_s"):
            r[key] = float(r[key]) if r.get(key, "") != "" else np.nan
        r["seed_means"] = r.get("seed_means") or ""
        r["episodes"], r["seeds"] = int(r["episodes"]), int(r.get("seeds") or 1)
        r["distinct_episodes"] = int(r.get("distinct_episodes") or r["episodes"])
        c = None if r["condition"] == "nominal" else stress.condition(r["task"], r["condition"])
        r["severity"] = None if c is None else next(s for s in c.severities if c.label(s) == r["label"])
    return rows


def write_tables(rows: list[dict[str, Any]], out: Path) -> str:
    write_csv(rows, out / "stress.csv")
    text = render_markdown(rows)
    (out / "stress.md").write_text(f"# Stress benchmark (registry version {stress.VERSION})\n\n" + text)
    return text


def write_heatmap(rows: list[dict[str, Any]], task: str, path: Path) -> Path:
    """Policy x condition: log10 of the mean over the policy's nominal mean; failed fractions marked."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    mine = [r for r in rows if r["task"] == task and r["condition"] != "nominal"]
    policies = list(dict.fromkeys(r["policy"] for r in mine))
    labels = list(dict.fromkeys(r["label"] for r in mine))
    value = np.full((len(policies), len(labels)), np.nan)
    failed = np.zeros_like(value)
    for r in mine:
        i, j = policies.index(r["policy"]), labels.index(r["label"])
        value[i, j] = np.log10(r["normalised"]) if r["normalised"] > 0 else np.nan
        failed[i, j] = r["failure_rate"]
    fig = Figure(figsize=(max(6.0, 0.32 * len(labels) + 2.0), 1.0 + 0.5 * len(policies)), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    image = ax.imshow(np.clip(value, -2, 2), cmap="RdBu_r", vmin=-2, vmax=2, aspect="auto")
    for i, j in zip(*np.nonzero(failed > 0)):
        ax.text(j, i, f"{100 * failed[i, j]:.0f}", ha="center", va="center", fontsize=6)
    ax.set_xticks(range(len(labels)), labels, rotation=90, fontsize=6)
    ax.set_yticks(range(len(policies)), [short_name(p) for p in policies], fontsize=7)
    ax.set_title(f"{task}: log10({stress.score(task).metric} / nominal); numbers: % failed", fontsize=8)
    fig.colorbar(image, ax=ax, fraction=0.02)
    fig.tight_layout()
    fig.savefig(path)
    return path


def write_degradation(rows: list[dict[str, Any]], task: str, path: Path) -> Path:
    """One panel per condition: each policy's mean over its nominal mean, against the severity,
    with the 95 % interval of the mean (seed-level where the row has several seeds) as a
    whisker in the same ratio."""
    from mrenvs.plotting import color, figure_page

    mine = [r for r in rows if r["task"] == task]
    policies = list(dict.fromkeys(r["policy"] for r in mine))
    panels = []
    for c in stress.conditions(task):
        cells = [r for r in mine if r["condition"] == c.name]
        if not cells:
            continue

        def panel(ax, c=c, cells=cells):
            numeric = all(isinstance(s, (int, float)) for s in c.severities)
            xs = list(c.severities) + ([c.nominal] if numeric and c.nominal is not None else [])
            order = np.argsort(xs) if numeric else np.arange(len(xs))
            for k, p in enumerate(policies):
                got = [next(r for r in cells if r["policy"] == p and r["severity"] == s)
                       for s in c.severities]
                ys = [r["normalised"] for r in got]
                # the 95 % interval of the mean (seed-level where the row has seeds), in the same ratio
                scale = [r["normalised"] / r["mean"] if r["mean"] else np.nan for r in got]
                lo = [r["ci_low"] * f for r, f in zip(got, scale)]
                hi = [r["ci_high"] * f for r, f in zip(got, scale)]
                if len(xs) > len(ys):
                    ys.append(1.0)  # the nominal run, by definition
                    lo.append(1.0)
                    hi.append(1.0)
                pos = np.array(xs, dtype=float)[order] if numeric else order
                y, ylo, yhi = (np.array(v, dtype=float)[order] for v in (ys, lo, hi))
                ax.plot(pos, y, marker="o", ms=3, lw=1, color=color(k), label=short_name(p))
                ok = np.isfinite(ylo) & np.isfinite(yhi) & (ylo > 0)
                ax.vlines(np.asarray(pos, dtype=float)[ok], ylo[ok], yhi[ok], color=color(k), lw=0.6,
                          alpha=0.6)
            if not numeric:
                ax.set_xticks(range(len(xs)), [str(s) for s in xs], fontsize=7)
            ax.set_yscale("log")
            ax.axhline(1.0, color="0.6", lw=0.6, ls=":")
            ax.set_title(f"{c.name} ({c.family})", fontsize=8)
            ax.tick_params(labelsize=7)
        panels.append(panel)
    if panels:
        first = panels[0]

        def with_legend(ax, first=first):
            first(ax)
            ax.legend(fontsize=6)
        panels[0] = with_legend
    return figure_page(panels, path, ncols=min(4, len(panels)), panel_size=(3.0, 2.4))


def replace_tables(doc: Path, text: str) -> None:
    """Put ``text`` between the ``TABLE_START`` and ``TABLE_END`` lines of ``doc``."""
    content = doc.read_text()
    if TABLE_START not in content or TABLE_END not in content:
        raise ValueError(f"{doc} has no {TABLE_START} ... {TABLE_END} block")
    head, rest = content.split(TABLE_START, 1)
    _, tail = rest.split(TABLE_END, 1)
    doc.write_text(f"{head}{TABLE_START}\n\n{text}\n{TABLE_END}{tail}")


def picture_paths(task: str, pictures: Path) -> tuple[Path, Path]:
    """The heatmap and the degradation curves of ``task`` under ``pictures``."""
    return pictures / f"stress_{task}_heatmap.png", pictures / f"stress_{task}_degradation.png"


def provenance(rows: list[dict[str, Any]]) -> str:
    """A line for a task's rows written by a run before the failure-aware rule and the
    seed-level statistics (their ``stress.csv`` rows have no ``ended_early`` column); empty
    for rows of the current suite."""
    old = [r for r in rows if not np.isfinite(float(r.get("ended_early", np.nan)))]
    if not old:
        return ""
    return ("These rows come from an earlier run of the suite, made before an episode that ended early "
            "was scored by its metric's rule and before the seed-level statistics: their means count "
            "an early-ended episode's own value, and their intervals resample the pooled episodes. "
            "Running the suite again on this task replaces them.\n\n")


def task_page(rows: list[dict[str, Any]], task: str, page: Path, pictures: Path, plots: bool,
              doc: Path | None) -> str:
    """The page of one task (``page``): its summary, its conditions, every cell's table and its
    pictures (linked from the page's folder)."""
    mine = [r for r in rows if r["task"] == task]
    text = f"# Stress suite: {task}\n\n"
    if doc is not None:
        text += f"[The stress suite]({os.path.relpath(doc, page.parent)})\n\n"
    text += provenance(mine)
    text += "## Summary\n\n" + answer_lines(mine, task) + "\n\n"
    text += "\n".join(task_summary(mine, task)) + "\n\n"
    body = render_markdown(mine).replace(f"### {task}\n", "## Every cell\n", 1)
    text += body + "\n"
    if plots:
        links = [os.path.relpath(p, page.parent) for p in picture_paths(task, pictures)]
        text += (f"\n## Pictures\n\n![{task}: policy x condition]({links[0]})\n\n"
                 f"![{task}: degradation over severity]({links[1]})\n")
    conditions = render_conditions([task]).replace(f"#### {task}\n", "", 1)
    text += "\n## The conditions\n\n" + conditions
    return text


def write_outputs(rows: list[dict[str, Any]], out: Path, plots: bool = True, doc: Path | None = None,
                  pictures: Path | None = None) -> str:
    """The tables, the pictures (under ``pictures``, default ``out``) and, with ``doc``, a page
    per task (``out/<task>.md``: its summary, every cell, its pictures and its conditions) and
    the summary block of a Markdown file (between ``TABLE_START`` and ``TABLE_END``: per task
    where each policy breaks and how it compares with the expert, with a link to its page)."""
    pictures = out if pictures is None else pictures
    text = write_tables(rows, out)
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    if plots:
        pictures.mkdir(parents=True, exist_ok=True)
        for task in tasks:
            heat, curves = picture_paths(task, pictures)
            write_heatmap(rows, task, heat)
            write_degradation(rows, task, curves)
    if doc is not None:
        block = ["## The answer", ""]
        for task in tasks:
            mine = [r for r in rows if r["task"] == task]
            page = out / f"{task}.md"
            page.write_text(task_page(rows, task, page, pictures, plots, doc))
            link = os.path.relpath(page, doc.parent)
            old = " (an earlier run, before the failure-aware rule)" if provenance(mine) else ""
            block += [answer_lines(mine, task) + f" Every cell, the pictures and the conditions: "
                      f"[{task}]({link}){old}.", ""]
        block += ["Per task and policy: the nominal score, the stressed configurations where the policy "
                  "fails half its episodes or more, and in how many it is better than the expert (its 95 % "
                  "interval wholly below the expert's mean), not distinguishable (≈) or worse.", ""]
        for task in tasks:
            mine = [r for r in rows if r["task"] == task]
            block += [f"### {task}", "", f"Score: `{stress.score(task).metric}`, "
                      f"{stress.score(task).description}.", "", *task_summary(mine, task), ""]
        replace_tables(doc, "\n".join(block))
    return text


def learned(spec: str) -> bool:
    """Whether ``spec`` is a learned policy (a zoo entry or a checkpoint), not expert, zero, random."""
    return spec == "zoo" or (":" in spec and not spec.startswith("expert"))


def checked_stress_policies(p: Parser, text: str, tasks: list[str], max_seeds: int | None = None
                            ) -> list[str]:
    """The ``--policies`` specs, every member of every task's rows built once
    (:func:`agents.evaluation.benchmark.check_policy`), so a bad spec is a usage error naming it before
    anything runs; a zoo spec must name a task of ``--tasks``, a row appear once."""
    specs = text.split(",")
    if "" in specs:
        p.error(f"--policies {text!r}: an empty policy name")
    for spec in specs:
        if spec.startswith(PREFIX) and spec[len(PREFIX):].split("/", 1)[0] not in tasks:
            p.error(f"--policies {spec}: its task is not among --tasks ({', '.join(tasks)})")
    for task in tasks:
        try:
            rows = task_policies(specs, task, max_seeds)
        except ValueError as exc:
            p.error(f"--policies: {exc}")
        names = [name for name, _ in rows]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            p.error(f"--policies: {', '.join(twice)} asked for twice on {task} ('zoo' is every zoo method)")
        for member in (m for _, members in rows for m in members):
            try:
                check_policy(member, task)
            except ValueError as exc:
                p.error(str(exc))
    return specs


def run(tasks: list[str], policies: list[str], episodes: int, seed: int, out: Path,
        plots: bool = True, names: list[str] | None = None, doc: Path | None = None,
        pictures: Path | None = None, max_cycles: int | None = None, spread: bool = False,
        max_seeds: int | None = None, keep: list[dict[str, Any]] | None = None
        ) -> tuple[list[dict[str, Any]], str]:
    """Every task's rows (:func:`run_task`), then the tables, pictures and ``doc`` (with the
    rows of ``keep`` whose task is not run: :func:`merged`). Learned
    policies run with one torch thread, as in the benchmark: the per-episode values are then the
    same in every run on a machine, and two threads fighting the machine's other jobs made a
    call ~40x slower (agents/policies/sb3_policy.py)."""
    if any(learned(s) for s in policies):
        _single_thread_torch()
    seeds = [seed + k for k in range(episodes)]
    rows = []
    for task in tasks:
        start = time.perf_counter()
        rows += run_task(task, policies, seeds, names, max_cycles=max_cycles, spread=spread,
                         max_seeds=max_seeds)
        print(f"{task}: {time.perf_counter() - start:.0f} s", flush=True)
    rows = merged(keep or [], rows)
    return rows, write_outputs(rows, out, plots, doc, pictures)


def merged(old: list[dict[str, Any]], new: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``new``'s rows with ``old``'s rows of every task ``new`` does not hold, the tasks in the
    registry's order (``--merge``: one task rerun, the others kept)."""
    ran = {r["task"] for r in new}
    rows = [r for r in old if r["task"] not in ran] + list(new)
    order = {t: k for k, t in enumerate(mrenvs.TASKS)}
    return sorted(rows, key=lambda r: order.get(r["task"], len(order)))  # stable within a task


def make_parser() -> Parser:
    p = Parser(prog=program("python -m agents.evaluation.stress"),
               description="Run policies on the stress conditions of mrenvs.stress.")
    p.add_argument("--tasks", default="all", help="comma-separated task names, or 'all'")
    p.add_argument("--policies", default="expert,zero,random",
                   help="comma-separated: expert[:KEY=VALUE...], zero, random, ppo:RUN, sac:RUN, "
                        "zoo:TASK/METHOD[/seed_K] (every seed), zoo (every zoo method of each task), "
                        "variants (the expert variants docs/RESULTS.md benchmarks, where a task has any)")
    p.add_argument("--conditions", default="all", help="comma-separated condition names, or 'all'")
    p.add_argument("--episodes", type=positive_int, default=8, help="episodes per (condition, policy)")
    p.add_argument("--max-cycles", type=positive_int, default=None,
                   help="every episode this many env steps (quick checks; the scores assume the full ones)")
    p.add_argument("--spread-seeds", action="store_true",
                   help="a zoo method's seeds share the --episodes episodes (episode i driven by seed "
                        "i mod seeds) instead of each seed driving all of them")
    p.add_argument("--zoo-seeds", type=positive_int, default=None, metavar="K",
                   help="a zoo method's first K seeds only (default: every seed); each seed network "
                        "costs a forward pass per env step, the episodes hardly anything")
    p.add_argument("--seed", type=non_negative_int, default=0, help="episode k uses seed + k")
    p.add_argument("--out", default="out/stress", help="folder for the tables and pictures")
    p.add_argument("--pictures", default=None, help="folder for the PNGs (default: --out)")
    p.add_argument("--doc", default=None, help="a Markdown file whose stress-tables block gets the tables")
    p.add_argument("--no-plots", action="store_true", help="write the tables only")
    p.add_argument("--merge", action="store_true",
                   help="keep the rows of the tasks not run from --out/stress.csv (rerun some tasks, "
                        "redraw every table, picture and --doc from all of them)")
    p.add_argument("--from-csv", action="store_true",
                   help="run nothing: redraw the tables, pictures and --doc block from --out/stress.csv")
    return p


def main(argv: list[str] | None = None) -> None:
    """Run the stress benchmark; a bad task, policy, condition or path ends it with one line on
    stderr and exit status 2 before anything runs."""
    p = make_parser()
    args = p.parse_args(argv)
    tasks = list(mrenvs.TASKS) if args.tasks == "all" else args.tasks.split(",")
    unknown = [t for t in tasks if t not in mrenvs.TASKS]
    if unknown or not tasks:
        p.error(f"--tasks: unknown task(s) {', '.join(map(repr, unknown)) or repr(args.tasks)}; "
                f"tasks are {', '.join(mrenvs.TASKS)} (or 'all')")
    names = None if args.conditions == "all" else args.conditions.split(",")
    if names is not None:
        known = {c.name for t in tasks for c in stress.conditions(t)}
        bad = [n for n in names if n not in known]
        if bad:
            p.error(f"--conditions: unknown condition(s) {bad}; these tasks have {sorted(known)}")
    policies = checked_stress_policies(p, args.policies, tasks, args.zoo_seeds)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        p.error(f"--out {out}: exists and is not a folder")
    doc = Path(args.doc) if args.doc else None
    pictures = Path(args.pictures) if args.pictures else None
    if doc is not None and (not doc.is_file() or TABLE_START not in doc.read_text()):
        p.error(f"--doc {doc}: not a file with a {TABLE_START} block")
    start = time.perf_counter()
    if args.from_csv:
        if not (out / "stress.csv").is_file():
            p.error(f"--from-csv: no {out / 'stress.csv'}")
        write_outputs(read_rows(out / "stress.csv"), out, not args.no_plots, doc, pictures)
    else:
        keep = read_rows(out / "stress.csv") if args.merge and (out / "stress.csv").is_file() else None
        run(tasks, policies, args.episodes, args.seed, out, not args.no_plots, names, doc, pictures,
            args.max_cycles, args.spread_seeds, args.zoo_seeds, keep)
    print(f"\ntables and pictures in {out}/ ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()

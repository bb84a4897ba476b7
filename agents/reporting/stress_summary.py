"""The answer of docs/STRESS.md, from the stress suite's rows (``stress.csv``).

Per task: where each policy fails at least half its episodes (its breaking points), and, cell
by cell (a condition at a severity), whether a policy's score is better than the expert's: its
95 % interval (:func:`agents.evaluation.stress.summarise`: the hierarchical seed-then-episode
bootstrap where a row has several training seeds, the episodes otherwise) lies wholly below the
expert's mean (every stress score is lower-is-better), wholly above it (worse), or contains it
(not distinguishable, ≈). Where the score is reported conditional on success (dislodging's
``rms_z_v``), a cell that fails more often than the expert's is worse whatever its score.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from ..policies.zoo import PREFIX

REFERENCE = "expert"
#: a policy breaks under a configuration where at least this fraction of its episodes fail
BREAKS_AT = 0.5
Verdict = Literal["better", "same", "worse", "n/a"]


def short_name(policy: str) -> str:
    """A policy's name in the tables and pictures: a zoo spec loses its task
    (``zoo:target_enclosing/ppo_shared`` -> ``zoo:ppo_shared``; each table is one task's)."""
    if policy.startswith(PREFIX) and "/" in policy:
        return PREFIX + policy[len(PREFIX):].split("/", 1)[1]
    return policy


def conditional(task: str) -> bool:
    """Whether ``task``'s stress score is reported conditional on success (its early-ended
    episodes left out of the mean), so that a cell's failures must be compared besides it."""
    import mrenvs
    import mrenvs.stress as stress

    return mrenvs.task_entry(task).metric(stress.score(task).metric).on_failure == "conditional"


def verdict(row: dict[str, Any], expert: dict[str, Any], on_success: bool = False) -> Verdict:
    """How ``row``'s score compares with the expert's mean in the same cell (lower is better).

    ``on_success``: the score is conditional on success (:func:`conditional`); then a cell
    with a larger failure rate than the expert's is worse, one that succeeds where the expert
    failed every episode better, and otherwise one is better only where it fails no more often
    than the expert."""
    ref, lo, hi = float(expert["mean"]), float(row["ci_low"]), float(row["ci_high"])
    more_failures = float(row["failure_rate"]) > float(expert["failure_rate"])
    if on_success and more_failures:
        return "worse"
    if on_success and not np.isfinite(ref) and np.isfinite(float(row["mean"])):
        return "better"  # the expert failed every episode, the policy not
    if not (np.isfinite(ref) and np.isfinite(lo) and np.isfinite(hi)):
        return "n/a"
    if hi < ref:
        return "better"
    if lo > ref:
        return "worse"
    return "same"


def number(x: float) -> str:
    """``x`` to 3 significant digits, without an exponent between 1e-4 and 1e6."""
    if not np.isfinite(x):
        return "n/a"
    text = f"{x:.3g}"
    if "e" in text and 1e-4 <= abs(x) < 1e6:
        v = float(text)
        text = f"{v:.0f}" if abs(v) >= 1 else f"{v:.7f}".rstrip("0")
    return text


def interval(row: dict[str, Any]) -> str:
    """``mean [low, high]`` of a row (the mean alone where the interval is a point)."""
    mean, lo, hi = (float(row[k]) for k in ("mean", "ci_low", "ci_high"))
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo == hi:
        return number(mean)
    return f"{number(mean)} [{number(lo)}, {number(hi)}]"


def breaking_points(rows: Sequence[dict[str, Any]], policy: str) -> list[str]:
    """The stressed configurations (labels, in the rows' order) where ``policy`` fails at least
    :data:`BREAKS_AT` of its episodes."""
    return [str(r["label"]) for r in rows if r["policy"] == policy and r["condition"] != "nominal"
            and float(r["failure_rate"]) >= BREAKS_AT]


def counts(rows: Sequence[dict[str, Any]], policy: str) -> dict[str, int]:
    """Over the stressed configurations: how many cells ``policy`` is better / ≈ / worse than the
    expert in (:func:`verdict`)."""
    expert = {r["label"]: r for r in rows if r["policy"] == REFERENCE}
    out = {"better": 0, "same": 0, "worse": 0, "n/a": 0}
    for r in rows:
        if r["policy"] == policy and r["condition"] != "nominal" and r["label"] in expert:
            out[verdict(r, expert[r["label"]], conditional(str(r["task"])))] += 1
    return out


def task_summary(rows: Sequence[dict[str, Any]], task: str) -> list[str]:
    """One task's summary table: per policy its nominal score, its breaking points and, against
    the expert, the stressed cells better / ≈ / worse."""
    mine = [r for r in rows if r["task"] == task]
    policies = list(dict.fromkeys(r["policy"] for r in mine))
    n_cells = len({r["label"] for r in mine if r["condition"] != "nominal"})
    lines = ["| policy | seeds | nominal score [95 % CI] | fails half its episodes or more under "
             f"(of {n_cells} stressed configurations) | against the expert: better / ≈ / worse |",
             "|---|---|---|---|---|"]
    for p in policies:
        nominal = next((r for r in mine if r["policy"] == p and r["condition"] == "nominal"), None)
        broken = breaking_points(mine, p)
        shown = ", ".join(f"`{b}`" for b in broken[:8])
        if len(broken) == n_cells:
            shown = "every one"
        elif len(broken) > 8:
            shown += f" and {len(broken) - 8} more"
        c = counts(mine, p)
        versus = "—" if p == REFERENCE else f"{c['better']} / {c['same']} / {c['worse']}"
        fails = "" if nominal is None or float(nominal["failure_rate"]) == 0 else \
            f" ({100 * float(nominal['failure_rate']):.0f} % failed)"
        seeds = int(nominal["seeds"]) if nominal is not None else 1
        lines.append(f"| {short_name(p)} | {seeds} | {interval(nominal) if nominal else '—'}{fails} | "
                     f"{len(broken)}{': ' + shown if broken else ''} | {versus} |")
    return lines


def answer_lines(rows: Sequence[dict[str, Any]], task: str) -> str:
    """One sentence per task: where the expert breaks, and how the learned policy that fares best
    against it (the most stressed cells better than the expert's less those worse) compares."""
    mine = [r for r in rows if r["task"] == task]
    n_cells = len({r["label"] for r in mine if r["condition"] != "nominal"})
    broken = breaking_points(mine, REFERENCE)
    listed = f" ({', '.join(f'`{b}`' for b in broken)})" if broken else ""
    text = (f"**{task}**: the expert fails half its episodes or more under {len(broken)} of {n_cells} "
            f"stressed configurations{listed}. ")
    learned = [p for p in dict.fromkeys(r["policy"] for r in mine) if p.startswith(PREFIX)]
    if not learned:
        return text + "No learned policy ran."
    scored = {p: counts(mine, p) for p in learned}
    best = max(learned, key=lambda p: (scored[p]["better"] - scored[p]["worse"], scored[p]["better"]))
    c = scored[best]
    seeds = next(int(r["seeds"]) for r in mine if r["policy"] == best)
    return text + (f"The learned policy that fares best against it, `{short_name(best)}` ({seeds} "
                   f"seed{'s' if seeds > 1 else ''}), is better in {c['better']}, not distinguishable in "
                   f"{c['same']} and worse in {c['worse']} of them.")

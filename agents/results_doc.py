"""Assemble docs/RESULTS.md from the benchmark outputs under ``docs/results/<task>/``.

    python -m agents.results_doc

A task the zoo holds (a method with >= 5 training seeds, :func:`agents.benchmark.zoo_tasks`)
gets its robust tables (``aggregate.csv``: IQM, mean and probability of improvement over
the expert, stratified-bootstrap intervals over seeds x episodes), the training budget of
every seed (from ``zoo/<task>/<method>/seed_<k>/config.json``) and its pictures. Any other
task keeps its single-seed table (``benchmark.csv``) and training record
(``training.md``), marked as not reproducible from the zoo. The hand-written reading is
``docs/results/reading.md``.
"""

from __future__ import annotations

import csv
import os
import platform
import shutil
from pathlib import Path

import mrenvs

from .benchmark import METHOD_LABELS, MIN_SEEDS, read_rows, render_markdown, zoo_tasks

HEADER = """# Expert vs learned: results

Every policy runs on the same 20 seeded episodes per task (seeds 0-19, the task's
`benchmark_config`), scored by the task's own episode summary (`agents/benchmark.py`). A
learned policy acts at the control period it was trained at (the from-scratch runs of
delayed_sync and manipulator_consensus train at 10 ms, `action_repeat=10`; the expert acts
every 1 ms): same starts, same plant.

Tasks with a zoo (learned methods trained with >= {min_seeds} independent seeds, every seed's
policy kept under `zoo/<task>/<method>/seed_<k>/`, see `agents/zoo.py`): each learned method is
a matrix of training seeds x episodes, aggregated as in "Deep RL at the Edge of the Statistical
Precipice" (`agents/statistics.py`): the interquartile mean (IQM) and the mean, each with a 95 %
stratified-bootstrap interval (episodes resampled, and within each episode the seeds), and
the probability that a seed of the method beats the expert on an episode (Mann-Whitney over
seed pairs per episode, averaged over episodes; 0.5 is a tie). Non-learned policies (expert,
zero, random) are one run. The performance profiles (`<task>_profile.png`: the fraction of
seed-episode values better than tau) and learning curves (`<task>_learning.png`: the first main
metric on the evaluation seeds 1000-1003 vs environment steps and vs wall-clock, mean and 95 %
band over seeds; where the first is a 0/1 outcome, dislodging's failure, the second too) are in
`docs/results/<task>/`. The checkpoint kept per seed is its best on the
evaluation seeds (disjoint from the benchmark's; the main metrics compared in order).
{single_seed}
Regenerate:

```bash
bash benchmarks/results.sh --from-zoo   # tables and plots from zoo/, no training (minutes)
bash benchmarks/results.sh              # everything: train every seed, export to zoo/, benchmark
```

Machine: {machine}. Training ran two runs at a time (`OMP_NUM_THREADS=1`, torch with one
thread), on a machine shared with other jobs, so the wall-clock figures are upper bounds of
what the runs need alone.
"""


SINGLE_SEED = """
Tasks without a zoo keep the single-seed (seed 0) rows of the earlier benchmark: mean over
episodes, 95 % percentile-bootstrap interval; they are not reproducible from the zoo.
"""


def zoo_training_lines(task: str) -> list[str]:
    """A table of the zoo's methods for ``task``: seeds, steps, wall-clock and the kept
    checkpoint's step per seed, and the train.py command of the first seed."""
    from .benchmark import zoo_policies
    from .zoo import read_config, seed_folders

    lines = ["| method | seeds | steps per seed | wall-clock per seed [s] | kept checkpoint's step per seed "
             "|", "|---|---|---|---|---|"]
    commands = []
    for spec in zoo_policies(task):
        if not spec.startswith("zoo:"):
            continue
        method = spec.split("/", 1)[1]
        cfgs = [read_config(f) for f in seed_folders(task, method)]
        steps = per_seed([c["zoo"]["trained_timesteps"] or c["timesteps"] for c in cfgs])
        seeds = ", ".join(str(c["seed"]) for c in cfgs)
        walls = ", ".join(f"{c['zoo']['wall_s']:.0f}" for c in cfgs)
        kept = ", ".join(f"{c['zoo']['checkpoint_step']:,}" for c in cfgs)
        label = f" {METHOD_LABELS[method]}" if method in METHOD_LABELS else ""
        lines.append(f"| `{spec}`{label} | {len(cfgs)} ({seeds}) | {' / '.join(f'{n:,}' for n in steps)}"
                     f"{cap_note(cfgs)} | {walls} | {kept} |")
        commands.append(f"- `{spec}` (seed {cfgs[0]['seed']}): `{cfgs[0]['command']}`")
    return lines + [""] + commands


def per_seed(values: list[int]) -> list[int]:
    """One value where every seed has it (SB3's rounded-up budget), else each seed's, in seed
    order (a wall-clock budget stops each run at its own step)."""
    return values[:1] if len(set(values)) == 1 else values


def cap_note(cfgs: list[dict]) -> str:
    """Which seeds the wall-clock cap stopped: a train.py run that ended short of its
    ``timesteps`` (the 20-minute ``timeout`` of benchmarks/results.sh), an ``agents.marl`` run
    stopped by its ``--minutes`` (its steps are agent-steps, frames x agents)."""
    sb3 = [c["seed"] for c in cfgs if c.get("backend") != "benchmarl"
           and (c["zoo"]["trained_timesteps"] or 0) < c["timesteps"]]
    marl = [c for c in cfgs if c.get("backend") == "benchmarl" and c["zoo"].get("stopped_by") == "minutes"]
    notes = [f"seeds {sb3} stopped by the 20-minute cap"] if sb3 else []
    if marl:
        minutes = sorted({f"{c['minutes']:g}" for c in marl})
        notes.append(f"seeds {[c['seed'] for c in marl]} stopped by the {'/'.join(minutes)}-minute budget")
    frames = per_seed([c["zoo"]["trained_frames"] for c in cfgs if c.get("backend") == "benchmarl"])
    if frames:
        notes.append(f"{' / '.join(f'{n:,}' for n in frames)} frames")
    return f" ({'; '.join(notes)})" if notes else ""


def aggregate_table(path: Path) -> str:
    """The three aggregate tables of one task's ``aggregate.csv``."""
    from .statistics import render_aggregate

    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for key in ("iqm", "iqm_low", "iqm_high", "mean", "mean_low", "mean_high", "poi", "poi_low",
                    "poi_high"):
            r[key] = float(r[key])
        for key in ("runs", "episodes", "finite"):
            r[key] = int(r[key])
    return render_aggregate(rows)


def zoo_section(task: str, folder: Path, img: Path) -> str:
    # the pictures the page shows are copied to docs/img/ (where the docs keep committed pictures)
    pictures = []
    for kind in ("profile", "learning"):
        source = folder / f"{task}_{kind}.png"
        if source.exists():
            shown = img / f"results_{task}_{kind}.png"
            shutil.copyfile(source, shown)
            pictures.append(f"![{task} {kind}](img/{shown.name})")
    pictures = "\n\n".join(pictures)
    older, rows = "", single_seed_rows(task, folder)
    if rows:
        table = render_markdown(rows).replace(f"### {task}\n", "").strip()
        older = ("Single-seed rows of the earlier benchmark (seed 0) for methods the zoo does not hold "
                 f"yet (not reproducible from the zoo; `docs/results/{task}/single_seed.csv`, "
                 f"`training.md`):\n\n{table}\n\n")
    return (f"## {task}\n\nFrom the zoo: `python -m agents.benchmark --from-zoo --tasks {task}`. "
            f"Per-episode values: `docs/results/{task}/episodes.csv`; per seed: "
            f"`docs/results/{task}/benchmark.md`.\n\n{aggregate_table(folder / 'aggregate.csv').strip()}\n\n"
            + "\n".join(zoo_training_lines(task)) + f"\n\n{older}{pictures}\n")


def single_seed_rows(task: str, folder: Path) -> list[dict]:
    """The earlier single-seed rows (``single_seed.csv``) of learned methods the zoo lacks,
    with the expert's rows beside them; empty when the zoo holds every such method."""
    from .zoo import methods

    path = folder / "single_seed.csv"
    if not path.exists():
        return []
    rows = read_rows(path)
    have = set(methods(task))
    missing = [r for r in rows if ":" in r["policy"] and not r["policy"].startswith("expert")
               and r["policy"].rsplit("/", 1)[-1].removeprefix(f"{task}_") not in have]
    if not missing:
        return []
    return [r for r in rows if r["policy"] == "expert"] + missing


def single_seed_section(task: str, folder: Path) -> str:
    table = folder / "single_seed.csv"
    body = render_markdown(read_rows(table if table.exists() else folder / "benchmark.csv"))
    body = body.replace(f"### {task}\n", "")
    record = folder / "training.md"
    training = record.read_text().strip() if record.exists() else ""
    return (f"## {task}\n\nSingle training seed (seed 0) per learned row; not reproducible from the zoo "
            f"(its runs were not kept).\n\n{body.strip()}\n\n{training}\n\nPlots: `docs/results/{task}/`.\n")


def main() -> None:
    root = Path(__file__).resolve().parent.parent
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    with_zoo = set(zoo_tasks())
    single_seed = "" if with_zoo >= set(mrenvs.TASKS) else SINGLE_SEED
    parts = [HEADER.format(machine=machine, min_seeds=MIN_SEEDS, single_seed=single_seed)]
    for task in mrenvs.TASKS:
        folder = root / "docs" / "results" / task
        if task in with_zoo and (folder / "aggregate.csv").exists():
            parts.append(zoo_section(task, folder, root / "docs" / "img"))
        elif (folder / "benchmark.csv").exists():
            parts.append(single_seed_section(task, folder))
        else:
            parts.append(f"## {task}\n\nNot run yet.\n")
    reading = root / "docs" / "results" / "reading.md"
    if reading.exists():
        parts.append(reading.read_text())
    (root / "docs" / "RESULTS.md").write_text("\n".join(parts))
    print(f"wrote {root / 'docs' / 'RESULTS.md'}")


if __name__ == "__main__":
    main()

"""Assemble docs/RESULTS.md and its per-task pages from the benchmark outputs under
``docs/results/<task>/``.

    python -m agents.reporting.results_doc

docs/RESULTS.md leads with the answer (:mod:`agents.reporting.answer`: where a learned method's
seed-level interval lies on the better side of the expert's mean, and where not), then the
general paragraphs of the hand-written reading (``docs/results/reading.md``), links to the
task pages and, collapsed, how the numbers are made. Each ``docs/results/<task>.md`` holds the
task's paragraphs of the reading, every learned method against the expert on every main
metric, and, for a task the zoo holds (a method with >= 5 training seeds,
:func:`agents.reporting.lineup.zoo_tasks`), its robust tables (``aggregate.csv``: the mean and
IQM over seeds and the probability of improvement over the expert, hierarchical-bootstrap
intervals with the seed as the unit, and the per-seed view; all but the mean collapsed), the
training budget of every seed and the settings that depart from the library's defaults (from
``zoo/<task>/<method>/seed_<k>/config.json``) and its pictures. Any other task keeps its
single-seed table (``benchmark.csv``) and training record (``training.md``), marked as not
reproducible from the zoo.
"""

from __future__ import annotations

import csv
import os
import platform
import shutil
from collections.abc import Iterable
from pathlib import Path

import mrenvs

from .lineup import METHOD_LABELS, MIN_SEEDS, zoo_tasks
from .tables import read_rows, render_markdown

INTRO = """# Expert vs learned: results

Every policy runs on the same 20 seeded episodes per task (seeds 0-19, the task's
`benchmark_config`), scored by the task's own episode summary, with every episode that ended
early scored as the worst value of its comparison. Each learned method is trained with
{min_seeds} independent seeds; its mean is over seeds, and its 95 % interval comes from a
bootstrap that resamples the seeds, then the episodes within each seed (how the numbers are
made: the note at the end of this page).
"""

ANSWER = """## The answer

A learned method is **better** than the expert on a metric where the 95 % interval of its
mean over seeds lies wholly on the better side of the expert's mean, **worse** where it lies
wholly on the other side, and not distinguishable (≈) where it contains it. Where learned
beats the expert:
"""

METHOD = """??? note "How the numbers are made: seeds, intervals, failure-aware scores"

    A learned policy acts at the control period it was trained at (the from-scratch runs of
    delayed_sync and manipulator_consensus train at 10 ms, `action_repeat=10`; the expert acts
    every 1 ms): same starts, same plant (`agents/evaluation/benchmark.py`).

    Tasks with a zoo (learned methods trained with >= {min_seeds} independent seeds, every seed's
    policy kept under `zoo/<task>/<method>/seed_<k>/`, see `agents/policies/zoo.py`): each learned
    method is a matrix of training seeds x episodes, and the training seed is the unit of the
    statistics (`agents/reporting/statistics.py`). The same seed's policy plays every episode, so
    its episodes are not independent draws: each seed is reduced to its mean over the 20
    episodes, and the tables give the **mean over seeds** (a collapsed seed counts as one seed of
    five) and the IQM over seeds. The 95 % intervals come from a hierarchical bootstrap that
    **resamples the seeds, then the episodes within each drawn seed**, with the expanded
    percentile interval that keeps its coverage at five seeds. The **probability of
    improvement** over the expert is, per seed, the fraction of episodes on which it beats the
    expert on the same episode (ties 1/2), averaged over seeds, with the same seed-level
    interval; the per-seed table of each task lists every seed's mean and P. A cell marked ≈ is
    **not distinguishable** from the expert: its interval contains the expert's mean (or 0.5
    for P). The expert, zero and random have no training seed (the expert and zero are
    deterministic given the episode): they are a single row, and their intervals resample the
    episodes, the episode being their unit.

    **Failure-aware metrics.** Each metric declares, beside its task (`TaskEntry.metrics`,
    `mrenvs/core/metrics.py`), how an episode that ended early (a termination: the task's
    failure) scores. Every error, cost and count here takes the **worst value the comparison
    holds** for that metric on an early end (or where the summary has no value, a statistic
    over a window never reached), so no policy gains on effort, transmissions or band
    violations by failing sooner; dislodging's `failure` flag is the outcome itself. The "ended
    early" column counts such episodes. The tables, bar charts and performance profiles use
    these scores.

    The performance profiles (per seed the fraction of its episodes better than tau, averaged
    over seeds) and learning curves (the first main metric on the evaluation seeds 1000-1003
    vs environment steps and vs wall-clock, mean and 95 % band over seeds; where the first is a
    0/1 outcome, dislodging's failure, the second too) are on each task's page. The checkpoint
    kept per seed is its best on the evaluation seeds (disjoint from the benchmark's; the main
    metrics compared in order). Every learned method's settings that depart from its library's
    defaults (SB3's PPO, sb3-contrib's RecurrentPPO, BenchMARL's MAPPO and IPPO, read from the
    installed packages) are listed on each task's page.
{single_seed}
    Machine: {machine}. Training ran two runs at a time (`OMP_NUM_THREADS=1`, torch with one
    thread), on a machine shared with other jobs, so the wall-clock figures are upper bounds of
    what the runs need alone.

## Regenerate

```bash
bash benchmarks/results.sh --from-zoo            # tables and plots from zoo/, no training (minutes)
python -m agents.evaluation.benchmark --rescore  # the tables and plots again from episodes.csv
python -m agents.reporting.results_doc           # then this page and its per-task pages
bash benchmarks/results.sh                       # everything: train every seed, export to zoo/, benchmark
```
"""


SINGLE_SEED = """
    Tasks without a zoo keep the single-seed (seed 0) rows of the earlier benchmark: mean over
    episodes, 95 % percentile-bootstrap interval; they are not reproducible from the zoo.
"""


def zoo_training_lines(task: str) -> list[str]:
    """A table of the zoo's methods for ``task``: seeds, steps, wall-clock and the kept
    checkpoint's step per seed, and the train.py command of the first seed."""
    from ..policies.zoo import portable_command, read_config, seed_folders
    from .lineup import zoo_policies

    lines = ["| method | seeds | steps per seed | wall-clock per seed [s] | CPU per seed [s] "
             "| kept checkpoint's step per seed |", "|---|---|---|---|---|---|"]
    commands = []
    for spec in zoo_policies(task):
        if not spec.startswith("zoo:"):
            continue
        method = spec.split("/", 1)[1]
        cfgs = [read_config(f) for f in seed_folders(task, method)]
        steps = per_seed([c["zoo"]["trained_timesteps"] or c["timesteps"] for c in cfgs])
        seeds = ", ".join(str(c["seed"]) for c in cfgs)
        walls = ", ".join(f"{c['zoo']['wall_s']:.0f}" for c in cfgs)
        cpus = ", ".join("–" if c["zoo"].get("cpu_s") is None else f"{c['zoo']['cpu_s']:.0f}" for c in cfgs)
        kept = ", ".join(f"{c['zoo']['checkpoint_step']:,}" for c in cfgs)
        label = f" {METHOD_LABELS[method]}" if method in METHOD_LABELS else ""
        lines.append(f"| `{spec}`{label} | {len(cfgs)} ({seeds}) | {' / '.join(f'{n:,}' for n in steps)}"
                     f"{cap_note(cfgs)} | {walls} | {cpus} | {kept} |")
        commands.append(f"- `{spec}` (seed {cfgs[0]['seed']}): `{portable_command(cfgs[0]['command'])}`")
    return lines + [""] + commands


#: the BenchMARL experiment settings that shape training (the rest is run plumbing: devices,
#: loggers, checkpoints, the evaluation agents.training.marl runs itself)
MARL_EXPERIMENT_KEYS = ("lr", "gamma", "adam_eps", "clip_grad_norm", "clip_grad_val", "share_policy_params",
                        "on_policy_collected_frames_per_batch", "on_policy_n_envs_per_worker",
                        "on_policy_n_minibatch_iters", "on_policy_minibatch_size")


def library_defaults(config: dict) -> dict[str, object]:
    """The library's own defaults of the settings a zoo seed's ``config`` records: SB3's PPO and
    SAC and sb3-contrib's RecurrentPPO (their constructors' and policies' keyword defaults), or
    BenchMARL's MAPPO / IPPO, experiment and MLP YAML files, read from the installed packages."""
    import dataclasses
    import inspect

    if config.get("backend") == "benchmarl":
        from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig
        from benchmarl.experiment import ExperimentConfig
        from benchmarl.models.mlp import MlpConfig

        algo = {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig}[config["algo"]]
        experiment = ExperimentConfig.get_from_yaml()
        out: dict[str, object] = dict(dataclasses.asdict(algo.get_from_yaml()))
        out.update({k: getattr(experiment, k) for k in MARL_EXPERIMENT_KEYS})
        out["num_cells"] = list(MlpConfig.get_from_yaml().num_cells)
        return out
    if config["algo"] == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO as algo_class
        from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy as policy_class
    elif config["algo"] == "sac":
        from stable_baselines3 import SAC as algo_class
        from stable_baselines3.sac.policies import SACPolicy as policy_class
    else:
        from stable_baselines3 import PPO as algo_class
        from stable_baselines3.common.policies import ActorCriticPolicy as policy_class
    out = {k: v.default for k, v in inspect.signature(algo_class.__init__).parameters.items()
           if v.default is not inspect.Parameter.empty}
    policy = {k: v.default for k, v in inspect.signature(policy_class.__init__).parameters.items()
              if v.default is not inspect.Parameter.empty}
    # SB3's default where net_arch is None: [64, 64] for PPO's actor and critic, [256, 256] for SAC's
    policy["net_arch"] = [256, 256] if config["algo"] == "sac" else [64, 64]
    out.update({f"policy_kwargs.{k}": v for k, v in policy.items()})
    out["normalize_obs"] = False  # no VecNormalize unless asked
    return out


def used_settings(config: dict) -> dict[str, object]:
    """The training settings a zoo seed's ``config`` records, flattened as :func:`library_defaults`
    names them."""
    if config.get("backend") == "benchmarl":
        out: dict[str, object] = dict(config["algo_kwargs"])
        out.update({k: config["experiment"][k] for k in MARL_EXPERIMENT_KEYS})
        out["num_cells"] = list(config["model"]["num_cells"])
        return out
    out = {k: v for k, v in config["algo_kwargs"].items() if k != "policy_kwargs"}
    policy = config["algo_kwargs"].get("policy_kwargs") or {}
    out.update({f"policy_kwargs.{k}": v for k, v in policy.items()})
    out["normalize_obs"] = bool(config.get("normalize_obs"))
    return out


def hyperparameter_lines(task: str) -> list[str]:
    """Per zoo method of ``task``: every training setting that departs from the library's default
    (the library's value beside it), and the training envs' departures from the benchmark's
    configuration; the same for every seed, or each seed's value."""
    from ..policies.zoo import read_config, seed_folders
    from .lineup import zoo_policies

    entry = mrenvs.task_entry(task)
    benchmark = entry.benchmark_config
    evaluated = entry.task.Config.from_kwargs(**benchmark)  # the benchmark's, defaults filled in
    lines = ["| method | setting | used | library default |", "|---|---|---|---|"]
    for spec in zoo_policies(task):
        if not spec.startswith("zoo:"):
            continue
        method = spec.split("/", 1)[1]
        cfgs = [read_config(f) for f in seed_folders(task, method)]
        try:
            defaults = library_defaults(cfgs[0])
        except ImportError as exc:
            lines.append(f"| `{method}` | (library defaults not read: {exc}) | | |")
            continue
        used = [used_settings(c) for c in cfgs]
        label = f"`{method}` ({'BenchMARL' if cfgs[0].get('backend') == 'benchmarl' else 'SB3'})"
        for key in used[0]:
            values = [u.get(key) for u in used]
            if key in defaults and all(v == defaults[key] for v in values):
                continue
            shown = f"{values[0]}" if all(v == values[0] for v in values) else " / ".join(map(str, values))
            lines.append(f"| {label} | `{key}` | {shown} | {defaults.get(key, '—')} |")
        for key in dict.fromkeys(k for c in cfgs for k in c.get("env", {})):
            values = [c.get("env", {}).get(key) for c in cfgs]
            if all(v == getattr(evaluated, key, None) for v in values):
                continue
            lines.append(f"| {label} | training env `{key}` | {values[0]} | benchmark's: "
                         f"{getattr(evaluated, key, '—')} |")
    return lines


def compute_hours() -> tuple[float, float, int]:
    """The zoo's training compute: CPU-hours where a seed recorded its CPU-seconds, wall-clock
    hours of the seeds that did not (a one-thread run uses at most one CPU-second a second, so
    these bound their CPU time), and the number of seeds."""
    from ..policies.zoo import methods, read_config, seed_folders

    cpu = wall = 0.0
    count = 0
    for task in mrenvs.TASKS:
        for method in methods(task):
            for folder in seed_folders(task, method):
                record = read_config(folder)["zoo"]
                if method.endswith("_final"):  # the same run as its best checkpoint's row
                    continue
                count += 1
                if record.get("cpu_s") is not None:
                    cpu += record["cpu_s"]
                else:
                    wall += record.get("wall_s") or 0.0
    return cpu / 3600, wall / 3600, count


def per_seed(values: list[int]) -> list[int]:
    """One value where every seed has it (SB3's rounded-up budget), else each seed's, in seed
    order (a wall-clock budget stops each run at its own step)."""
    return values[:1] if len(set(values)) == 1 else values


def cap_note(cfgs: list[dict]) -> str:
    """Which seeds the wall-clock cap stopped: a train.py run that ended short of its
    ``timesteps`` (the 20-minute ``timeout`` of benchmarks/results.sh), an ``agents.training.marl`` run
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
    """The aggregate tables and the per-seed view of one task's ``aggregate.csv``."""
    from .statistics import parse_rows, render_aggregate

    with open(path, newline="") as f:
        return render_aggregate(parse_rows(list(csv.DictReader(f))))


def read_aggregate(path: Path) -> list[dict[str, object]]:
    """One task's ``aggregate.csv``, numbers as numbers."""
    from .statistics import parse_rows

    with open(path, newline="") as f:
        return parse_rows(list(csv.DictReader(f)))


def collapsed(title: str, body: str, kind: str = "info") -> str:
    """``body`` in a collapsible block (mkdocs-material's ``???``, pymdownx.details)."""
    inner = "\n".join(("    " + line) if line.strip() else "" for line in body.strip().splitlines())
    return f'??? {kind} "{title}"\n\n{inner}\n'


#: the titles :func:`agents.reporting.statistics.render_aggregate` opens its tables with
AGGREGATE_TITLES = ("Mean over seeds", "IQM over seeds", "Probability of improvement", "Per seed")


def split_aggregate(text: str) -> list[tuple[str, str]]:
    """The ``(title, table)`` parts of :func:`aggregate_table`'s text, in order."""
    parts: list[tuple[str, str]] = []
    for block in text.strip().split("\n\n"):
        first = block.splitlines()[0]
        if first.startswith(AGGREGATE_TITLES):
            parts.append((first.rstrip(":"), ""))
        elif parts:
            title, body = parts[-1]
            parts[-1] = (title, f"{body}\n\n{block}".strip())
    return parts


def zoo_section(task: str, folder: Path, img: Path) -> str:
    """The tables, training record, settings and pictures of ``task``'s page (the zoo's rows)."""
    # the pictures the page shows are copied to docs/img/ (where the docs keep committed pictures)
    pictures = []
    for kind in ("profile", "learning"):
        source = folder / f"{task}_{kind}.png"
        if source.exists():
            shown = img / f"results_{task}_{kind}.png"
            shutil.copyfile(source, shown)
            pictures.append(f"![{task} {kind}](../img/{shown.name})")
    older, rows = "", single_seed_rows(task, folder)
    if rows:
        table = render_markdown(rows).replace(f"### {task}\n", "").strip()
        older = collapsed("Single-seed rows of the earlier benchmark, for methods the zoo does not hold yet",
                          f"Seed 0, not reproducible from the zoo (`docs/results/{task}/single_seed.csv`, "
                          f"`training.md`):\n\n{table}") + "\n"
    parts = split_aggregate(aggregate_table(folder / "aggregate.csv"))
    shown, hidden = parts[0], parts[1:]
    blocks = "\n".join(collapsed(title, body) for title, body in hidden)
    return (f"## Tables\n\nFrom the zoo: `python -m agents.evaluation.benchmark --from-zoo --tasks {task}`. "
            f"Per-episode values: `docs/results/{task}/episodes.csv`; per seed: "
            f"`docs/results/{task}/benchmark.md`.\n\n{shown[0]}:\n\n{shown[1]}\n\n{blocks}\n"
            + matched_section(task, folder)
            + collapsed("Training: seeds, steps, wall-clock and CPU time, commands",
                        "\n".join(zoo_training_lines(task))) + "\n"
            + collapsed("Settings that depart from the library's defaults",
                        "From the zoo's `config.json`; every other setting is the library's.\n\n"
                        + "\n".join(hyperparameter_lines(task))) + "\n"
            + older + ("## Pictures\n\n" + "\n\n".join(pictures) + "\n" if pictures else ""))


MATCHED_INTRO = """Every learned method trained for the same number of agent-steps, {budget} per seed
({seeds} seeds each), tuned shared PPO among them: what each method makes of the same
compute. These rows are their own comparison (an episode that ended early takes the worst value
among these rows and the references), so they never move the headline rows above. Mean over
seeds [95 % CI] of every main metric, and whether the interval lies on the better side of the
expert's mean (**better**), contains it (≈) or lies on the other side (worse):"""


def matched_budgets(folder: Path) -> dict[str, list[dict[str, object]]]:
    """A task's rows at a matched budget (``matched.csv``: each row's comparison in its
    ``budget`` column), by budget label (``"2M"``)."""
    from .lineup import METHOD_NAME

    order = {m: k for k, m in enumerate(METHOD_LABELS)}

    def rank(row: dict[str, object]) -> tuple[int, bool]:  # the references first, then the headline's order
        name = str(row["method"])
        if not name.startswith("zoo:"):
            return (-1, False)
        parts = METHOD_NAME.fullmatch(name.rsplit("/", 1)[-1])
        return (order.get(parts["base"], len(order)), bool(parts["final"]))

    path = folder / "matched.csv"
    out: dict[str, list[dict[str, object]]] = {}
    for row in read_aggregate(path) if path.exists() else []:
        out.setdefault(str(row.pop("budget")), []).append(row)
    # stable: a method's metrics keep their order
    return {budget: sorted(rows, key=rank) for budget, rows in out.items()}


def matched_section(task: str, folder: Path) -> str:
    """The task page's table of every method at a matched budget (empty where none was trained)."""
    from .answer import comparisons, task_verdict_table
    from .statistics import render_aggregate

    text = ""
    for budget, rows in matched_budgets(folder).items():
        learned = [r for r in rows if str(r["method"]).startswith("zoo:")]
        seeds = sorted({int(r["runs"]) for r in learned})  # type: ignore[call-overload]
        verdicts = task_verdict_table(comparisons(task, rows))
        full = split_aggregate(render_aggregate(rows))
        text += (f"## Every method at {budget} agent-steps\n\n"
                 + MATCHED_INTRO.format(budget=budget, seeds="/".join(map(str, seeds))) + "\n\n"
                 + "\n".join(verdicts) + "\n\n"
                 + "\n".join(collapsed(f"At {budget}: {title}", body) for title, body in full) + "\n")
    return text


def single_seed_rows(task: str, folder: Path) -> list[dict]:
    """The earlier single-seed rows (``single_seed.csv``) of learned methods the zoo lacks,
    with the expert's rows beside them; empty when the zoo holds every such method."""
    from ..policies.zoo import methods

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
    return (f"## Tables\n\nSingle training seed (seed 0) per learned row; not reproducible from the zoo "
            f"(its runs were not kept).\n\n{body.strip()}\n\n{training}\n\nPlots: `docs/results/{task}/`.\n")


def split_reading(text: str, tasks: Iterable[str]) -> tuple[str, dict[str, str]]:
    """docs/results/reading.md split into its general paragraphs (the main page's) and, per
    task, the paragraphs that open with the task's name in bold (``**task**``; its page's)."""
    tasks = list(tasks)
    general, per_task = [], {t: [] for t in tasks}
    body = text.strip()
    if body.startswith("## "):  # the file's own heading; the pages give theirs
        body = body.split("\n", 1)[1] if "\n" in body else ""
    for para in body.strip().split("\n\n"):
        owner = next((t for t in tasks if para.lstrip().startswith(f"**{t}**")), None)
        (per_task[owner] if owner else general).append(para.strip())
    return "\n\n".join(general), {t: "\n\n".join(p) for t, p in per_task.items()}


def task_page(task: str, reading: str, comps: list, body: str) -> str:
    """docs/results/<task>.md: the task's reading, its learned methods against the expert, then
    the tables (the long ones collapsed), the training record, the settings and the pictures."""
    from .answer import task_verdict_table

    verdicts = task_verdict_table(comps)
    against = ("## Against the expert\n\nMean over seeds [95 % CI] of every main metric, and whether "
               "the interval lies on the better side of the expert's mean (**better**), contains it "
               "(≈) or lies on the other side (worse).\n\n" + "\n".join(verdicts) + "\n\n"
               ) if verdicts else ""
    return (f"# Results: {task}\n\n[All results](../RESULTS.md) · the task: [{task}](../tasks/{task}.md)\n\n"
            + (f"{reading}\n\n" if reading else "") + against + body)


def pages(root: Path) -> dict[Path, str]:
    """Every page this module writes (docs/RESULTS.md, docs/results/<task>.md, docs/TUNING.md),
    by path, from the benchmark outputs under docs/results/ and the zoo's records."""
    from .answer import comparisons, summary_table, wins_lines

    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    with_zoo = set(zoo_tasks())
    single_seed = "" if with_zoo >= set(mrenvs.TASKS) else SINGLE_SEED
    reading_path = root / "docs" / "results" / "reading.md"
    general, per_task = split_reading(reading_path.read_text() if reading_path.exists() else "", mrenvs.TASKS)
    out: dict[Path, str] = {}
    found = {}
    links = []
    for task in mrenvs.TASKS:
        folder = root / "docs" / "results" / task
        comps = []
        if task in with_zoo and (folder / "aggregate.csv").exists():
            comps = comparisons(task, read_aggregate(folder / "aggregate.csv"))
            body = zoo_section(task, folder, root / "docs" / "img")
        elif (folder / "benchmark.csv").exists():
            body = single_seed_section(task, folder)
        else:
            body = "Not run yet.\n"
        found[task] = comps
        out[root / "docs" / "results" / f"{task}.md"] = task_page(task, per_task[task], comps, body)
        links.append(f"- [{task}](results/{task}.md)")
    cpu_h, wall_h, seeds = compute_hours()
    compute = (f"**Compute.** The zoo's {seeds} trained seeds took {cpu_h + wall_h:.1f} CPU-hours: "
               f"{cpu_h:.1f} measured as the CPU-seconds of their processes, {wall_h:.1f} counted as "
               "wall-clock for the seeds trained before CPU time was recorded (a one-thread run uses "
               "at most one CPU-second a second). Each task's page gives every seed's steps, "
               "wall-clock and CPU time.\n")
    main = [INTRO.format(min_seeds=MIN_SEEDS), ANSWER, "\n".join(wins_lines(found)), "",
            "Per task, the first main metric and the count of (learned method, main metric) pairs "
            "on each side (each task's page has every metric):", "", "\n".join(summary_table(found)), ""]
    matched = matched_summary(root)
    if matched:
        main += ["## Every method at a matched budget", "",
                 "Every learned method trained for the same agent-steps per seed, tuned shared PPO "
                 "among them, on the task's first main metric (each task's page has every metric and "
                 "the last checkpoints; **better**, ≈ and worse as above):", "", *matched, ""]
    if general:
        main += ["### Reading", "", general, ""]
    main += ["## Per task", "", "Each task's page: its reading, every learned method against the expert on "
             "every main metric, the aggregate and per-seed tables, the training record, the settings "
             "and the pictures.", "", "\n".join(links), "", compute,
             METHOD.format(machine=machine, min_seeds=MIN_SEEDS, single_seed=single_seed)]
    out[root / "docs" / "RESULTS.md"] = "\n".join(main)
    out[root / "docs" / "TUNING.md"] = tuning_page(root)
    return out


def matched_summary(root: Path) -> list[str]:
    """RESULTS.md's table of the matched budgets: per task and method (its best checkpoints; the
    task's page also has the last), the first main metric's mean over seeds [95 % CI] and its
    verdict against the expert."""
    from .answer import _label, cell, comparisons
    from .statistics import metric_of

    word = {"better": "**better**", "same": "≈", "worse": "worse", "n/a": "n/a"}
    lines = ["| task | budget per seed | first main metric | method | mean over seeds [95 % CI] |",
             "|---|---|---|---|---|"]
    for task in mrenvs.TASKS:
        for budget, rows in matched_budgets(root / "docs" / "results" / task).items():
            comps = comparisons(task, rows)
            if not comps:
                continue
            first = comps[0].metric
            info = metric_of(task, first)
            head = (f"| [{task}](results/{task}.md) | {budget} | `{first}` ({info.unit}, "
                    f"{info.direction} is better) |")
            lines.append(f"{head} expert | {cell(comps[0].expert)} |")
            blank = "| | | |"
            for c in comps:
                if c.metric == first and not c.method.endswith("_final"):
                    label = _label(c.method).replace(f", {budget} agent-steps", "")
                    lines.append(f"{blank} {label} | {word[c.verdict]} {cell(c.mean)} |")
    return lines if len(lines) > 2 else []


TUNING_HEADER = """# Tuning

The headline method of every task, parameter-shared PPO, was tuned with a small random search
on Ray Tune before the headline rows were trained: 16 trials per task, each trained at 2M
agent-steps (a fifth of the headline budget) from training seed 0 and scored on 8 evaluation
episodes (seeds 1000 onwards, disjoint from the benchmark's 0-19). The search covers the
learning rate (log-uniform on [1e-4, 1e-3]), the entropy coefficient (0, 1e-3, 1e-2), the
discount gamma as an effective horizon `1 / (1 - gamma)` of 1, 3 and 10 s of the task's
control period, GAE's lambda (0.9, 0.95, 0.98), the width of the two hidden layers (64, 128,
256) and VecNormalize's observation and reward normalisation (both on or both off). Trials are
ranked as the benchmark compares policies: each main metric scored with its failure rule, the
expert's and the zero policy's episodes on the same seeds in the comparison, the first metric
deciding and the others breaking ties. The best trial's settings are the task's section of
`agents/training/hyperparams.toml`, which `train.py` uses by default; the residual runs take the same
settings except their exploration noise.

One training seed per trial: a ranking at this budget is noisy, and the sentences under each
table say how much each setting moved the first metric across the trials. Rerun a search:

```bash
python -m agents.training.tuning --config sweeps/tune_target_enclosing.yaml --publish docs/results/tuning
```
"""


def tuning_page(root: Path) -> str:
    """docs/TUNING.md: the searches' tables that docs/results/tuning holds, per task."""
    parts = [TUNING_HEADER]
    for task in mrenvs.TASKS:
        table = root / "docs" / "results" / "tuning" / f"{task}.md"
        parts.append(table.read_text().strip() + "\n" if table.exists() else
                     f"## {task}\n\nNot tuned yet: its rows use the untuned defaults.\n")
    return "\n".join(parts)


def main() -> None:
    root = Path(__file__).resolve().parents[2]
    for path, text in pages(root).items():
        path.write_text(text)
        print(f"wrote {path.relative_to(root)}")


if __name__ == "__main__":
    main()

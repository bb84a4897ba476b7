"""Hyperparameter search for one task's headline method, on Ray Tune.

    python -m agents.training.tuning --config sweeps/tune_target_enclosing.yaml
    python -m agents.training.tuning --config sweeps/tune_target_enclosing.yaml --table-only

The YAML file (see ``sweeps/tune_*.yaml``) names one task, the method (``algo``, ``mode``),
the reduced budget of a trial (``timesteps``), how many trials Tune's random search draws
(``num_samples``, from ``search_seed``) and the search space. Each trial trains with
``train.py``'s own code and is scored on the evaluation seeds (``eval_seed`` onwards),
which are disjoint from the benchmark's (0 onwards).

The search space maps a name to one distribution, ``{loguniform: [LOW, HIGH]}``,
``{uniform: [LOW, HIGH]}`` or ``{choice: [V, ...]}``. A name is an algorithm keyword
(``learning_rate``, ``ent_coef``, ``gamma``, ``gae_lambda``, ...), ``env.KEY`` of the
task's configuration, or one of two shorthands: ``net_width`` (two hidden layers of that
width for actor and critic) and ``normalize`` (VecNormalize's observation and reward
normalisation, both on or both off).

Trials are ranked as the benchmark compares policies: each main metric of the task is
scored with its failure rule (:func:`mrenvs.core.metrics.failure_aware_scores`), the
comparison being every trial's episodes with the expert's and the zero policy's on the same
seeds; the first main metric decides, the next ones break ties. The table
(``tuning.md``/``tuning.csv`` under ``out``) lists every trial, failed ones included, with
the references, the chosen settings as a ``hyperparams.toml`` section and one sentence per
searched name on how much it mattered (a rank correlation for a range, the median score per
value for a choice).
"""

from __future__ import annotations

import csv
import json
import math
import re
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs

from ..argparsing import Parser, program

DEFAULTS: dict[str, Any] = {
    "algo": "ppo", "mode": "shared", "seed": 0, "timesteps": 2_000_000, "num_envs": 256,
    "num_samples": 16, "search_seed": 0, "env": {}, "space": {}, "eval_episodes": 8,
    "eval_seed": 1000, "cpus_per_trial": 1, "num_cpus": 2, "out": "runs/tuning",
}
DISTRIBUTIONS = ("loguniform", "uniform", "choice")
SHORTHANDS = ("net_width", "normalize")


def load_spec(path: str | Path) -> dict[str, Any]:
    """The tuning file merged over :data:`DEFAULTS`; ``ValueError`` naming the file and the
    problem for a missing or unparsable file, an unknown key, task or distribution."""
    from .sweep import read_mapping

    path = Path(path)
    spec = {**DEFAULTS, **read_mapping(path, "tuning")}
    # the trials run in folders of Tune's choosing: a relative out is the caller's
    spec["out"] = str(Path(spec["out"]).resolve())
    unknown = sorted(set(spec) - set(DEFAULTS) - {"task"})
    if unknown:
        raise ValueError(f"{path}: unknown keys {unknown} (known: {sorted(DEFAULTS) + ['task']})")
    if spec.get("task") not in mrenvs.TASKS:
        raise ValueError(f"{path}: task must be one of {list(mrenvs.TASKS)}, got {spec.get('task')!r}")
    if not isinstance(spec["space"], dict) or not spec["space"]:
        raise ValueError(f"{path}: space must map at least one name to a distribution")
    for name, dist in spec["space"].items():
        if not (isinstance(dist, dict) and len(dist) == 1 and next(iter(dist)) in DISTRIBUTIONS):
            raise ValueError(f"{path}: space: {name} must be one of "
                             f"{{{', '.join(d + ': [...]' for d in DISTRIBUTIONS)}}}, got {dist!r}")
        (kind, args), = dist.items()
        if not isinstance(args, list) or not args or (kind != "choice" and len(args) != 2):
            raise ValueError(f"{path}: space: {name}: {kind} takes "
                             f"{'a list of values' if kind == 'choice' else '[LOW, HIGH]'}, got {args!r}")
        if kind == "loguniform" and not 0 < args[0] < args[1]:
            raise ValueError(f"{path}: space: {name}: loguniform needs 0 < LOW < HIGH, got {args}")
    for key in ("timesteps", "num_envs", "num_samples", "eval_episodes"):
        if not (isinstance(spec[key], int) and spec[key] >= 1):
            raise ValueError(f"{path}: {key} must be an integer >= 1, got {spec[key]!r}")
    return spec


def trial_config(spec: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    """The full train.py configuration of the trial with searched values ``params``."""
    from .train import UsageError, algo_hyperparameters, build_config, parse_args

    argv = ["--task", spec["task"], "--algo", spec["algo"], "--mode", spec["mode"],
            "--timesteps", str(spec["timesteps"]), "--seed", str(spec["seed"]),
            "--num-envs", str(spec["num_envs"]), "--eval-episodes", str(spec["eval_episodes"]),
            "--eval-seed", str(spec["eval_seed"]), "--eval-every", str(10 * spec["timesteps"]),
            "--checkpoint-every", str(spec["timesteps"])]
    cfg = build_config(parse_args(argv))
    cfg["env"].update(spec["env"])
    known = algo_hyperparameters(spec["algo"])
    for key, value in params.items():
        if key == "net_width":
            kw = dict(cfg["algo_kwargs"].get("policy_kwargs", {}))
            kw["net_arch"] = [int(value), int(value)]
            cfg["algo_kwargs"]["policy_kwargs"] = kw
        elif key == "normalize":
            cfg["normalize_obs"] = cfg["normalize_reward"] = bool(value)
        elif key.startswith("env."):
            cfg["env"][key[4:]] = value
        elif key in known:
            cfg["algo_kwargs"][key] = value
        else:
            raise UsageError(f"space: {key} is not a hyperparameter of {spec['algo']}, env.KEY or "
                             f"one of {SHORTHANDS}")
    return cfg


def check_spec(spec: dict[str, Any], path: str | Path = "tuning") -> None:
    """Refuse, before Tune starts, a space whose names or first values the trials would refuse."""
    from .train import UsageError, make_vec_env

    first = {name: _first_value(dist) for name, dist in spec["space"].items()}
    try:
        make_vec_env(trial_config(spec, first))
    except UsageError as exc:
        raise ValueError(f"{path}: {exc}") from None


def _first_value(dist: dict[str, list]) -> Any:
    (kind, args), = dist.items()
    return args[0]


def param_space(spec: dict[str, Any]) -> dict[str, Any]:
    from ray import tune

    make = {"loguniform": lambda a: tune.loguniform(*a), "uniform": lambda a: tune.uniform(*a),
            "choice": tune.choice}
    return {name: make[kind](args) for name, dist in spec["space"].items()
            for kind, args in dist.items()}


def episode_record(result: Any) -> dict[str, Any]:
    """The main metrics' per-episode values and early ends of one evaluation (JSON-able)."""
    from ..evaluation.benchmark import metric_values

    entry = mrenvs.task_entry(result.task)
    return {"metrics": {k: [None if not math.isfinite(v) else v for v in metric_values(result, k)]
                        for k in entry.main_metrics},
            "ended_early": result.early().tolist()}


def run_trial(config: dict[str, Any]) -> None:
    """Tune's function trainable: train at the reduced budget, evaluate on the evaluation seeds."""
    from ray import tune

    from ..evaluation.benchmark import evaluate
    from .train import policy_factory, train

    spec = config["spec"]
    params = {k: v for k, v in config.items() if k != "spec"}
    cfg = trial_config(spec, params)
    run = Path(spec["out"]).resolve() / "trials" / tune.get_context().get_trial_id()
    started = time.perf_counter()
    model = train(cfg, run)
    wall = time.perf_counter() - started
    seeds = [spec["eval_seed"] + k for k in range(spec["eval_episodes"])]
    result = evaluate(spec["task"], policy_factory(model, cfg), seeds, config=cfg["env"])
    record = {"params": params, "wall_s": wall, "agent_steps": int(model.num_timesteps),
              **episode_record(result)}
    (run / "tuning_trial.json").write_text(json.dumps(record))
    tune.report({"episodes": json.dumps(record), "wall_s": wall})


def references(spec: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The expert's and the zero policy's episodes on the evaluation seeds, in the trials'
    task configuration at the task's own control period: a trial may train at a longer one
    (``action_repeat`` of a from-scratch ``scratch_env``), at which an expert's sampled loop
    can be unstable, as the benchmark runs each policy at its own period."""
    from ..evaluation.benchmark import evaluate
    from .train import build_config, parse_args

    env = build_config(parse_args(["--task", spec["task"]]))["env"]
    env.update(spec["env"])
    env.pop("action_repeat", None)
    seeds = [spec["eval_seed"] + k for k in range(spec["eval_episodes"])]
    return {name: episode_record(evaluate(spec["task"], name, seeds, config=env))
            for name in ("expert", "zero")}


def run_search(spec: dict[str, Any], retry_failed: bool = False) -> Path:
    """Run (or resume) the search; the table is written by :func:`write_table`.

    On a resume, ``retry_failed`` trains again from scratch the trials that failed (say, a worker
    killed from outside); otherwise they stay failed and are listed as such in the table."""
    import ray
    from ray import tune
    from ray.tune.search.basic_variant import BasicVariantGenerator

    out = Path(spec["out"]).resolve()
    storage = out / "tune"
    if not ray.is_initialized():
        ray.init(num_cpus=spec["num_cpus"], include_dashboard=False, log_to_driver=False)
    trainable = tune.with_resources(run_trial, {"cpu": spec["cpus_per_trial"]})
    if tune.Tuner.can_restore(storage / "search"):  # a search cut short goes on where it stopped
        tuner = tune.Tuner.restore(str(storage / "search"), trainable, resume_errored=False,
                                   restart_errored=retry_failed)
    else:
        tuner = tune.Tuner(
            trainable, param_space={"spec": spec, **param_space(spec)},
            tune_config=tune.TuneConfig(num_samples=spec["num_samples"], search_alg=BasicVariantGenerator(
                random_state=spec["search_seed"], max_concurrent=spec["num_cpus"])),
            run_config=tune.RunConfig(name="search", storage_path=str(storage),
                                      failure_config=tune.FailureConfig(max_failures=0), verbose=0))
    grid = tuner.fit()
    failed = []
    for result in grid:
        if result.error is not None:
            # a trial whose worker died before it started reports no config
            params = {k: v for k, v in (result.config or {}).items() if k != "spec"}
            err = "".join(traceback.format_exception_only(type(result.error), result.error)).strip()
            failed.append({"params": params, "error": err[-300:]})
    (out / "failed.json").write_text(json.dumps(failed, default=str))
    return out


#: a trial folder's name: ``run_trial_<experiment>_<5-digit index>_<index>_<params>...``, or, for a
#: trial restarted on a resume (``--retry-failed``), ``run_trial_<new id>_<index>_<params>...``
TRIAL_FOLDER = re.compile(r"run_trial_[0-9a-f]+(?:_\d{5})?_(\d+)_")


def trial_index(folder: str) -> str:
    """The trial's index in its search, five digits, from its folder's name."""
    match = TRIAL_FOLDER.match(folder)
    if match is None:
        raise ValueError(f"not a Tune trial folder: {folder!r}")
    return f"{int(match.group(1)):05d}"


def load_trials(out: Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The finished trials' records, read from what each reported to Tune (its ``result.json``
    under ``out/tune``), and the failed ones."""
    done = []
    for path in sorted((out / "tune" / "search").glob("*/result.json")):
        reports = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        reports = [r for r in reports if "episodes" in r]
        if not reports:
            continue
        record = json.loads(reports[-1]["episodes"])
        record["trial"] = trial_index(path.parent.name)
        done.append(record)
    failed_path = out / "failed.json"
    failed = json.loads(failed_path.read_text()) if failed_path.exists() else []
    return done, failed


def scored_means(task: str, records: dict[str, dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per record its main metrics' mean over episodes, each scored by the metric's failure rule
    with every record in the comparison."""
    from mrenvs.core.metrics import failure_aware_scores

    entry = mrenvs.task_entry(task)
    early = {k: np.asarray(r["ended_early"], bool) for k, r in records.items()}
    out: dict[str, dict[str, float]] = {k: {} for k in records}
    for key in entry.main_metrics:
        raw = {k: np.array([np.nan if v is None else v for v in r["metrics"][key]], float)
               for k, r in records.items()}
        scored = failure_aware_scores(entry.metric(key), raw, early)
        for k, v in scored.items():
            out[k][key] = float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")
    return out


def ranking(task: str, scores: dict[str, dict[str, float]], names: list[str]) -> list[str]:
    """``names`` best first: the first main metric decides, the next ones break ties."""
    entry = mrenvs.task_entry(task)

    def key(name: str) -> tuple[float, ...]:
        out = []
        for m in entry.main_metrics:
            v = scores[name][m]
            v = math.inf if not math.isfinite(v) else v
            out.append(v if entry.metric(m).lower_is_better else -v)
        return tuple(out)

    return sorted(names, key=key)


def sensitivity(spec: dict[str, Any], trials: list[dict[str, Any]], scores: dict[str, dict[str, float]]
                ) -> list[str]:
    """One sentence per searched name on how the first main metric moved with it."""
    from scipy.stats import spearmanr

    entry = mrenvs.task_entry(spec["task"])
    main = entry.main_metrics[0]
    metric = entry.metric(main)
    better = "lower" if metric.lower_is_better else "higher"
    lines = []
    for name, dist in spec["space"].items():
        (kind, args), = dist.items()
        values = [t["params"][name] for t in trials]
        y = np.array([scores[t["trial"]][main] for t in trials])
        if kind == "choice":
            parts = []
            for v in args:
                sel = [y[i] for i, x in enumerate(values) if x == v and np.isfinite(y[i])]
                if sel:
                    parts.append(f"{_fmt(np.median(sel))} at {v} ({len(sel)} trials)")
            lines.append(f"- **{name}**: the median {main} ({metric.unit}, {better} is better) is "
                         + ", ".join(parts) + ".")
        else:
            ok = np.isfinite(y)
            if ok.sum() < 3:
                lines.append(f"- **{name}**: fewer than three finished trials; no correlation.")
                continue
            rho = float(spearmanr(np.asarray(values, float)[ok], y[ok]).statistic)
            lines.append(f"- **{name}** (searched on [{_fmt(args[0])}, {_fmt(args[1])}]): Spearman "
                         f"ρ = {rho:+.2f} between the value and {main} ({better} is better) over "
                         f"{int(ok.sum())} trials.")
    return lines


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, (float, np.floating)) else str(v)


def chosen_section(spec: dict[str, Any], params: dict[str, Any]) -> str:
    """The chosen settings as the task's ``hyperparams.toml`` lines."""
    cfg = trial_config(spec, params)
    kw = {k: cfg["algo_kwargs"][k] for k in params if k in cfg["algo_kwargs"]}
    kw["policy_kwargs"] = cfg["algo_kwargs"].get("policy_kwargs", {})
    body = ", ".join(f"{k} = {_toml(v)}" for k, v in kw.items())
    lines = [f"[{spec['task']}]", f"{spec['algo']} = {{ {body} }}"]
    if "normalize" in params:
        lines += [f"normalize_obs = {_toml(bool(params['normalize']))}",
                  f"normalize_reward = {_toml(bool(params['normalize']))}"]
    return "\n".join(lines)


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.4g}" if "e" not in f"{v:.4g}" else f"{v:.3e}"
    return json.dumps(v)


def write_table(spec: dict[str, Any]) -> str:
    """``tuning.md`` and ``tuning.csv`` under ``out`` from the finished trials and the references."""
    out = Path(spec["out"]).resolve()
    trials, failed = load_trials(out)
    if not trials:
        raise ValueError(f"{out}: no finished trials to tabulate")
    task = spec["task"]
    entry = mrenvs.task_entry(task)
    refs = references(spec)
    records = {t["trial"]: t for t in trials} | refs
    scores = scored_means(task, records)
    order = ranking(task, scores, [t["trial"] for t in trials])
    by_id = {t["trial"]: t for t in trials}
    names = list(spec["space"])
    header = ["rank", "trial", *names, *entry.main_metrics, "ended early", "wall s"]
    rows = []
    for rank, tid in enumerate(order, 1):
        t = by_id[tid]
        rows.append([rank, tid, *(t["params"][n] for n in names),
                     *(scores[tid][m] for m in entry.main_metrics),
                     f"{sum(t['ended_early'])}/{len(t['ended_early'])}", round(t["wall_s"])])
    for ref in ("expert", "zero"):
        r = refs[ref]
        rows.append(["", ref, *([""] * len(names)), *(scores[ref][m] for m in entry.main_metrics),
                     f"{sum(r['ended_early'])}/{len(r['ended_early'])}", ""])
    for f in failed:
        rows.append(["", "failed", *(f["params"].get(n, "") for n in names),
                     *([""] * len(entry.main_metrics)), f["error"].replace("|", "/")[:120], ""])
    with open(out / "tuning.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    units = {m: entry.metric(m) for m in entry.main_metrics}
    head = [*header[:2 + len(names)],
            *(f"{m} ({units[m].unit}, {'↓' if units[m].lower_is_better else '↑'})"
              for m in entry.main_metrics),
            *header[-2:]]
    lines = [f"# Tuning: {task}, {spec['algo']} ({spec['mode']})", "",
             f"{len(trials)} trials of Tune's random search (seed {spec['search_seed']}), "
             f"{spec['timesteps']:,} agent-steps each, training seed {spec['seed']}, scored on "
             f"{spec['eval_episodes']} evaluation episodes (seeds {spec['eval_seed']} onwards) with "
             f"each metric's failure rule; the first metric ranks, the others break ties. "
             f"{len(failed)} failed. `wall s` is a trial's training time on the machine it ran on, "
             "beside other jobs (for scale, not a rate).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(c) for c in row) + " |")
    lines += ["", "## How much each setting mattered", "", *sensitivity(spec, trials, scores), "",
              "## Chosen", "", "```toml", chosen_section(spec, by_id[order[0]]["params"]), "```", ""]
    text = "\n".join(lines)
    (out / "tuning.md").write_text(text)
    (out / "trials.json").write_text(json.dumps({"trials": trials, "failed": failed, "references": refs},
                                                default=str))
    return text


def publish(spec: dict[str, Any], docs: Path) -> list[Path]:
    """Copy the search's table, its CSV and its trial records to ``docs/<task>.{md,csv,json}``
    (the table's title one level down, for the page that gathers the tasks)."""
    out = Path(spec["out"])
    docs.mkdir(parents=True, exist_ok=True)
    task = spec["task"]
    text = (out / "tuning.md").read_text().replace("# Tuning: ", "## ", 1).replace("\n## ", "\n### ")
    written = [docs / f"{task}.md", docs / f"{task}.csv", docs / f"{task}.json"]
    written[0].write_text(text)
    written[1].write_text((out / "tuning.csv").read_text())
    written[2].write_text((out / "trials.json").read_text())
    return written


def make_parser() -> Parser:
    p = Parser(prog=program("agents.training.tuning"), description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True, help="tuning YAML file (see sweeps/tune_*.yaml)")
    p.add_argument("--table-only", action="store_true",
                   help="write the table from the finished trials without running any")
    p.add_argument("--publish", default=None, metavar="DIR",
                   help="also copy the table, its CSV and the trial records to DIR/<task>.* (the docs "
                        "keep them in docs/results/tuning)")
    p.add_argument("--retry-failed", action="store_true",
                   help="when resuming a search, train its failed trials again from scratch")
    return p


def main(argv: list[str] | None = None) -> None:
    from ..argparsing import fail

    p = make_parser()
    args = p.parse_args(argv)
    try:
        spec = load_spec(args.config)
        check_spec(spec, args.config)
    except ValueError as exc:
        fail(str(exc), p.prog)
    if not args.table_only:
        run_search(spec, retry_failed=args.retry_failed)
    print(write_table(spec))
    if args.publish:
        for path in publish(spec, Path(args.publish)):
            print(f"wrote {path}")


if __name__ == "__main__":
    main()

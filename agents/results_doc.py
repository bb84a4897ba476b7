"""Assemble docs/RESULTS.md from the benchmark outputs of ``benchmarks/results.sh``.

    python -m agents.results_doc

Reads ``docs/results/<task>/benchmark.csv`` (the measured rows), ``runs/walltime.txt`` (training
wall-clock), ``runs/*/config.json`` (training budgets) and the hand-written reading
in ``docs/results/reading.md``.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import mrenvs

from .benchmark import read_rows, render_markdown

HEADER = """# Expert vs learned: results

Every policy runs on the same 20 seeded episodes per task (seeds 0-19, the task's
`benchmark_config`), scored by the task's own episode summary. Mean over episodes,
95 % percentile-bootstrap confidence interval in brackets (`agents/benchmark.py`).
Learned rows: PPO (stable-baselines3) trained by `train.py` with the defaults of
`agents/hyperparams.toml`, seed 0, on this project's 2-core CPU machine (shared with
other jobs while these ran), each capped at 30 minutes of wall-clock; the checkpoint
used is the best on the evaluation seeds 1000-1003 (disjoint from the benchmark's; the
task's main metrics compared in order, so a tie on the first is broken by the next).

Regenerate everything (training, benchmark, plots under `docs/results/<task>/`, this
file):

```bash
bash benchmarks/results.sh            # or: bash benchmarks/results.sh TASK ...
python -m agents.results_doc
```

Machine: {machine}.
"""


def main() -> None:
    root = Path(__file__).resolve().parent.parent
    walls = {}
    wt = root / "runs" / "walltime.txt"
    if wt.exists():
        for line in wt.read_text().splitlines():
            name, seconds, _ = line.split()
            walls[Path(name).name] = int(seconds)
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    parts = [HEADER.format(machine=machine)]
    for task in mrenvs.TASKS:
        table = root / "docs" / "results" / task / "benchmark.csv"
        if not table.exists():
            parts.append(f"## {task}\n\nNot run yet.\n")
            continue
        # rendered from the measured rows (the same renderer as the benchmark's own table)
        body = render_markdown(read_rows(table)).replace(f"### {task}\n", "")
        runs = []
        for mode in ("shared", "residual"):
            name = f"{task}_ppo_{mode}"
            cfg_path = root / "runs" / name / "config.json"
            if cfg_path.exists():
                cfg = json.loads(cfg_path.read_text())
                best = root / "runs" / name / "checkpoints" / "best.json"
                picked = json.loads(best.read_text())["timesteps"] if best.exists() else "latest"
                runs.append(f"`ppo:runs/{name}`: {cfg['timesteps']:,} steps, "
                            f"{walls.get(name, '?')} s wall-clock, checkpoint at step {picked}; "
                            f"`{cfg['command']}`")
        parts.append(f"## {task}\n\n{body.strip()}\n\n" + "\n".join(f"- {r}" for r in runs)
                     + f"\n\nPlots: `docs/results/{task}/`.\n")
    reading = root / "docs" / "results" / "reading.md"
    if reading.exists():
        parts.append(reading.read_text())
    (root / "docs" / "RESULTS.md").write_text("\n".join(parts))
    print(f"wrote {root / 'docs' / 'RESULTS.md'}")


if __name__ == "__main__":
    main()

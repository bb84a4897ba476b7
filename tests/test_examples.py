"""Each tutorial in examples/ runs end to end with its ``--quick`` settings.

Every script runs as a subprocess (``python examples/NN_name.py --quick --out DIR``) in a
temporary working directory, exactly as a reader would run it; the assertions are on
what it prints and on the files it writes. The numbers docs/getting_started.md quotes from
``examples/03_train_ppo.py``'s default run are compared with a fresh run: the expert and zero
rows in the default run of the tests, the whole table (the PPO row included) in a slow test.
"""

from __future__ import annotations

import csv
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
GETTING_STARTED = ROOT / "docs" / "getting_started.md"
#: the quoted table's rows by the policy spec the example benchmarks
QUOTED_POLICIES = {"expert": "expert", "PPO, 50k timesteps": "ppo", "zero": "zero"}


def run_example(name: str, cwd: Path, *args: str, timeout: float = 300) -> str:
    path = str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=path)
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{name} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def read_benchmark(path: Path) -> dict[tuple[str, str], float]:
    """``{(policy, metric): mean}`` from a ``benchmark.csv``."""
    with open(path) as f:
        return {(row["policy"], row["metric"]): float(row["mean"]) for row in csv.DictReader(f)}


def quoted_ppo_table() -> dict[tuple[str, str], tuple[float, float, float]]:
    """``{(policy, metric): (mean, low, high)}`` of the table getting_started.md quotes from
    ``examples/03_train_ppo.py``'s default run (policies ``expert``, ``ppo``, ``zero``)."""
    text = GETTING_STARTED.read_text().split("Its default run (`python examples/03_train_ppo.py`", 1)[1]
    lines = [line for line in text.split("\n\n", 2)[1].splitlines() if line.startswith("|")]
    metrics = [re.sub(r" \[.*\]$", "", c.strip()) for c in lines[0].strip("|").split("|")[1:]]
    table = {}
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        for metric, cell in zip(metrics, cells[1:]):
            numbers = [float(x) for x in re.findall(r"-?[\d.]+(?:e[+-]?\d+)?", cell)]
            mean, low, high = numbers if len(numbers) == 3 else (numbers[0],) * 3
            table[(QUOTED_POLICIES[cells[0]], metric)] = (mean, low, high)
    return table


def assert_matches_quote(policy: str, metric: str, mean: float, rel: float) -> None:
    quoted = quoted_ppo_table()[(policy, metric)][0]
    # the page gives 4 significant digits
    assert math.isclose(mean, quoted, rel_tol=rel, abs_tol=5e-4), (policy, metric, mean, quoted)


def test_the_quoted_table_covers_the_benchmark():
    import mrenvs

    table = quoted_ppo_table()
    metrics = mrenvs.task_entry("target_enclosing").main_metrics
    assert set(table) == {(p, m) for p in ("expert", "ppo", "zero") for m in metrics}


def test_03_quoted_expert_and_zero_rows_match_a_seeded_run():
    """The expert and zero rows of the quoted table, rerun on the same seeds (numpy, CPU
    independent to the quoted 4 digits)."""
    import mrenvs
    from agents.evaluation.benchmark import evaluate, tabulate

    config = dict(mrenvs.task_entry("target_enclosing").benchmark_config)
    rows = tabulate([evaluate("target_enclosing", policy, [0, 1, 2], config=config)
                     for policy in ("expert", "zero")])
    for row in rows:  # the task never ends early, so the comparison's failure rule changes nothing
        assert_matches_quote(row["policy"], row["metric"], row["mean"], rel=1e-3)
    assert len(rows) == 8, rows


def test_every_tutorial_is_tested():
    scripts = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    # 04_torchrl.py needs the marl extra: its test skips without it
    assert scripts == ["01_paper_figure.py", "02_custom_controller.py", "03_train_ppo.py", "04_torchrl.py"]


def test_01_paper_figure(tmp_path: Path):
    out = run_example("01_paper_figure.py", tmp_path, "--quick", "--out", "figs")
    assert "target_enclosing: 200 steps, t_end = 10 s" in out
    radius = float(re.search(r"radius_error_max\s+([\d.eE+-]+)", out).group(1))
    assert 0.0 < radius < 10.0
    written = re.findall(r"wrote (\S+\.png)", out)
    names = {Path(p).name for p in written}
    assert names == {"target_enclosing_main_error.png", "target_enclosing_signals.png",
                     "target_enclosing_positions.png"}
    for p in written:
        png = tmp_path / p if not Path(p).is_absolute() else Path(p)
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000, png


def test_02_custom_controller(tmp_path: Path):
    out = run_example("02_custom_controller.py", tmp_path, "--quick", "--out", "bench")
    assert re.search(r"PettingZoo loop, seed 0: t = 20 s, worst radius error [\d.]+ m", out)
    for policy in ("expert", "proportional", "zero"):
        assert re.search(rf"^\| {policy} \|", out, re.MULTILINE), policy
    table = read_benchmark(tmp_path / "bench" / "benchmark.csv")
    assert (tmp_path / "bench" / "benchmark.md").exists()
    for policy in ("expert", "proportional", "zero"):
        for metric in ("radius_error_max", "spacing_error_deg_max", "control_effort", "min_distance"):
            assert math.isfinite(table[(policy, metric)]), (policy, metric)
    # the proportional law does what it should: far better than doing nothing
    assert table[("proportional", "radius_error_max")] < 0.5 * table[("zero", "radius_error_max")]
    assert table[("proportional", "spacing_error_deg_max")] < table[("zero", "spacing_error_deg_max")]
    assert table[("zero", "control_effort")] == 0.0


@pytest.mark.filterwarnings("ignore")
def test_03_train_ppo(tmp_path: Path):
    pytest.importorskip("stable_baselines3")
    out = run_example("03_train_ppo.py", tmp_path, "--quick", "--out", "run")
    run = tmp_path / "run"
    assert (run / "checkpoints" / "latest.zip").exists() and (run / "config.json").exists()
    assert "evaluations on the evaluation seeds (eval.csv)" in out
    with open(run / "eval.csv") as f:
        evals = list(csv.DictReader(f))
    assert len(evals) >= 2 and int(evals[-1]["timesteps"]) >= 2000
    table = read_benchmark(run / "benchmark" / "benchmark.csv")
    policies = {policy for policy, _ in table}
    assert policies == {"expert", "ppo:run", "zero"}
    assert all(math.isfinite(v) for (policy, metric), v in table.items() if metric != "min_distance")
    assert re.search(r"^\| ppo:run \|", out, re.MULTILINE)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore")
def test_03_default_run_gives_the_quoted_table(tmp_path: Path):
    """``python examples/03_train_ppo.py`` (50k timesteps, about a minute) prints the table the
    docs quote. The PPO row comes from a seeded training run; torch's float reductions may
    differ across CPU models, so it is compared to 5 %, the expert and zero rows to 0.1 %."""
    pytest.importorskip("stable_baselines3")
    run_example("03_train_ppo.py", tmp_path, "--out", "run", timeout=900)
    table = read_benchmark(tmp_path / "run" / "benchmark" / "benchmark.csv")
    for (policy, metric), mean in table.items():
        name = "ppo" if policy.startswith("ppo:") else policy
        if (name, metric) in quoted_ppo_table():
            assert_matches_quote(name, metric, mean, rel=0.05 if name == "ppo" else 1e-3)


def test_04_torchrl_runs_until_episodes_end_and_prints_their_summary(tmp_path: Path):
    pytest.importorskip("torchrl", reason="needs the marl extra (pip install -e '.[marl]')")
    out = run_example("04_torchrl.py", tmp_path, "--quick")
    ended = re.search(r"^(\d+) episodes ended; the last one of each of the (\d+) envs", out, re.M)
    ended = int(ended.group(1))
    assert ended >= 8, out
    for metric in ("radius_error_max", "spacing_error_deg_max", "control_effort", "min_distance"):
        value = float(re.search(rf"^  {metric}: ([\d.eE+-]+) ", out, re.M).group(1))
        assert math.isfinite(value), (metric, out)

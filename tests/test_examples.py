"""Each tutorial in examples/ runs end to end with its ``--quick`` settings.

Every script runs as a subprocess (``python examples/NN_name.py --quick --out DIR``) in a
temporary working directory, exactly as a reader would run it; the assertions are on
what it prints and on the files it writes.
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


def test_every_tutorial_is_tested():
    scripts = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    # 04_torchrl.py needs the marl extra: tests/test_marl.py runs it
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

"""The command lines fail like Unix tools: one stderr line naming the problem, exit status 2,
nothing written. ``train.py`` (and ``python -m agents.training.train``),
``python -m agents.evaluation.benchmark`` and ``train.py sweep``; plus every flag's help and
default, the real number of timesteps before training, and the checkpoint the benchmark loaded.

Every bad-input case runs in this process through the entry point's ``main`` (an exception
other than ``SystemExit(2)`` fails the test, so a traceback cannot hide); the cases of
the issue's list also run as real processes, a few at a time from one fixture (each
spends most of its seconds importing torch).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[1]
TRAIN = [sys.executable, str(ROOT / "train.py")]
TRAIN_M = [sys.executable, "-m", "agents.training.train"]
BENCH = [sys.executable, "-m", "agents.evaluation.benchmark"]
TE = ["--task", "target_enclosing"]

# name: (command, files to create in the empty working folder first, words the one line must hold)
CASES: dict[str, tuple[list[str], dict[str, str], list[str]]] = {
    "train-task": (TRAIN + ["--task", "nosuch"], {}, ["--task", "nosuch"]),
    "train-no-task": (TRAIN, {}, ["--task is required"]),
    "train-env-key": (TRAIN + TE + ["--env", "nosuch=1"], {}, ["--env", "nosuch"]),
    "train-m-env-key": (TRAIN_M + TE + ["--env", "nosuch=1"], {}, ["--env", "nosuch"]),
    "train-env-value": (TRAIN + TE + ["--env", "max_cycles=-1"], {}, ["max_cycles", "-1"]),
    "train-env-form": (TRAIN + TE + ["--env", "max_cycles"], {}, ["--env", "KEY=VALUE"]),
    "train-hp-key": (TRAIN + TE + ["--hp", "nosuch=1"], {}, ["--hp", "nosuch"]),
    "train-hp-json": (TRAIN + TE + ["--hp", "n_steps=abc"], {}, ["n_steps", "JSON"]),
    "train-hp-type": (TRAIN + TE + ["--hp", "batch_size=1.5"], {}, ["batch_size", "integer"]),
    "train-hp-value": (TRAIN + TE + ["--hp", "n_steps=-3"], {}, ["--hp", "n_steps"]),
    "train-timesteps": (TRAIN + TE + ["--timesteps", "-5"], {}, ["--timesteps", "-5"]),
    "train-resume-missing": (TRAIN + ["--resume", "nowhere"], {}, ["--resume", "nowhere", "no such"]),
    "train-resume-not-run": (TRAIN + ["--resume", "."], {"notes.txt": "x"}, ["--resume", "config.json"]),
    "train-resume-with-task": (TRAIN + ["--resume", "."] + TE, {}, ["--resume", "--task"]),
    "bench-task": (BENCH + ["--tasks", "nosuch"], {}, ["--tasks", "nosuch"]),
    "bench-episodes": (BENCH + ["--episodes", "-2"], {}, ["--episodes", "-2"]),
    "bench-policy": (BENCH + ["--tasks", "target_enclosing", "--policies", "expert,nosuch"], {},
                     ["--policies", "nosuch"]),
    "bench-jobs": (BENCH + ["--jobs", "2"], {}, ["--jobs", "--from-zoo"]),
    "bench-run-missing": (BENCH + ["--tasks", "target_enclosing", "--policies", "ppo:nowhere"], {},
                          ["ppo:nowhere", "config.json"]),
    "sweep-file": (TRAIN + ["sweep", "--config", "nosuch.yaml"], {}, ["nosuch.yaml", "no such"]),
    "sweep-task": (TRAIN + ["sweep", "--config", "s.yaml"], {"s.yaml": "tasks: [nosuch]\n"},
                   ["s.yaml", "nosuch"]),
    "sweep-key": (TRAIN + ["sweep", "--config", "s.yaml"],
                  {"s.yaml": "tasks: [target_enclosing]\nnosuch: 1\n"}, ["s.yaml", "nosuch"]),
    "sweep-grid-key": (TRAIN + ["sweep", "--config", "s.yaml"],
                       {"s.yaml": "tasks: [target_enclosing]\ngrid: {nosuch: [1]}\n"}, ["grid", "nosuch"]),
    "sweep-env-key": (TRAIN + ["sweep", "--config", "s.yaml"],
                      {"s.yaml": "tasks: [target_enclosing]\nenv: {nosuch: 1}\n"}, ["env", "nosuch"]),
    "sweep-value": (TRAIN + ["sweep", "--config", "s.yaml"],
                    {"s.yaml": "tasks: [target_enclosing]\ntimesteps: -5\n"}, ["timesteps", "-5"]),
}


# the cases issue 19 lists, run as processes: one per entry point and kind of mistake
PROCESS_CASES = ["train-task", "train-env-key", "train-m-env-key", "train-hp-key", "train-resume-missing",
                 "bench-task", "bench-episodes", "sweep-file"]


def _prepare(name: str, base: Path) -> tuple[Path, set[str]]:
    cwd = base / name
    cwd.mkdir()
    for rel, text in CASES[name][1].items():
        (cwd / rel).write_text(text)
    return cwd, _listing(cwd)


def _listing(cwd: Path) -> set[str]:
    return {str(p.relative_to(cwd)) for p in cwd.rglob("*")}


def _check_one_line(name: str, returncode: int, stdout: str, stderr: str) -> None:
    assert returncode == 2, (returncode, stderr[-2000:])
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "error:" in lines[0] and "Traceback" not in stderr
    for word in CASES[name][2]:
        assert word in lines[0], (word, lines[0])
    assert stdout == ""


def _run_process(name: str, base: Path) -> tuple[subprocess.CompletedProcess, set[str], set[str]]:
    cwd, before = _prepare(name, base)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run(CASES[name][0], cwd=cwd, capture_output=True, text=True, timeout=180, env=env)
    return res, before, _listing(cwd)


@pytest.fixture(scope="module")
def processes(tmp_path_factory):
    base = tmp_path_factory.mktemp("cli")
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {name: pool.submit(_run_process, name, base) for name in PROCESS_CASES}
        return {name: f.result() for name, f in futures.items()}


@pytest.mark.parametrize("name", PROCESS_CASES)
def test_bad_input_process_exits_2_with_one_line_and_writes_nothing(processes, name):
    res, before, after = processes[name]
    _check_one_line(name, res.returncode, res.stdout, res.stderr)
    assert after == before, f"left behind: {sorted(after - before)}"


def _entry_point(cmd: list[str]):
    from agents.evaluation import benchmark
    from agents.training import cli, train

    if cmd[:2] == TRAIN:
        return cli.main, cmd[2:]
    if cmd[:3] == TRAIN_M:
        return train.main, cmd[3:]
    assert cmd[:3] == BENCH
    return benchmark.main, cmd[3:]


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_fails_in_one_line_with_status_2_and_writes_nothing(tmp_path, monkeypatch, capsys, name):
    cwd, before = _prepare(name, tmp_path)
    monkeypatch.chdir(cwd)
    main, argv = _entry_point(CASES[name][0])
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    out = capsys.readouterr()
    _check_one_line(name, exit_.value.code, out.out, out.err)
    assert _listing(cwd) == before, f"left behind: {sorted(_listing(cwd) - before)}"


@pytest.mark.parametrize("module", ["training.train", "evaluation.benchmark", "training.sweep"])
def test_every_flag_has_help_with_its_default(module):
    import importlib

    parser = importlib.import_module(f"agents.{module}").make_parser()
    formatter = parser._get_formatter()
    for action in parser._actions:
        if action.dest == "help":
            continue
        text = formatter._get_help_string(action)
        assert action.help, action.option_strings
        assert "default" in text or "required" in text, (action.option_strings, text)


def test_actual_timesteps_are_printed_and_the_benchmark_names_its_checkpoint(tmp_path, capsys):
    from stable_baselines3 import PPO

    from agents.evaluation import benchmark
    from agents.training import train

    run = tmp_path / "run"
    train.main(TE + ["--num-envs", "1", "--hp", "n_steps=32", "--hp", "batch_size=64", "--hp", "n_epochs=1",
                     "--hp", 'policy_kwargs={"net_arch": [8]}', "--env", "max_cycles=40",
                     "--eval-every", "1000000", "--timesteps", "200", "--out", str(run)])
    out = capsys.readouterr().out
    first = out.splitlines()[0]
    # 200 rounded up to whole rollouts of 32 steps x 6 rows, said before training starts
    assert first == ("training to 384 timesteps, --timesteps 200 rounded up to whole rollouts of 192 "
                     "(n_steps 32 x 6 rows)")
    latest = run / "checkpoints" / "latest.zip"
    assert PPO.load(latest).num_timesteps == 384
    assert json.loads((run / "config.json").read_text())["timesteps"] == 200

    benchmark.main(["--tasks", "target_enclosing", "--policies", f"expert,ppo:{run}", "--episodes", "1",
                    "--no-plots", "--out", str(tmp_path / "bench")])
    line = next(x for x in capsys.readouterr().out.splitlines() if f"ppo:{run}" in x)
    assert f"(loaded {latest}, step 384)" in line

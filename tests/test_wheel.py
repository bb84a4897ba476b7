"""The wheel is the product: it carries its data and console scripts and runs outside the tree.

``python -m build --wheel`` runs on a copy of the repository's files (what git tracks or
would track; no stale ``build/`` folder can leak into the wheel). The fast test reads the
wheel's contents; the slow one installs it into a fresh venv in a temporary folder
(``--system-site-packages``, so the heavy dependencies are not downloaded again, but
``mrenvs`` itself comes from the wheel: the test checks where it is imported from) and
runs, from that folder, the README's main job in its smallest form (one episode per
policy and task), 2,048 training steps, one benchmark episode of the trained policy, the
grader on a starter and the headless viewer.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TASKS = ("target_enclosing", "leader_following", "manipulator_consensus", "delayed_sync", "dislodging")
SCRIPTS = ("mrenvs-train", "mrenvs-benchmark", "mrenvs-grade", "mrenvs-play")


def _source_files() -> list[str]:
    """The files of the working tree that git tracks or would track (not the ignored ones)."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs a git checkout to know which files make the source tree")
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
                         cwd=ROOT, capture_output=True, check=True)
    return [f for f in out.stdout.decode().split("\0") if f and (ROOT / f).is_file()]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    pytest.importorskip("build", reason="needs the 'build' package (pip install build)")
    work = tmp_path_factory.mktemp("wheel")
    src = work / "src"
    for name in _source_files():
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, src / name)
    # --no-isolation: build with this environment's setuptools (CI may have no index)
    subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation",
                    "--outdir", str(work / "dist")], cwd=src, check=True, capture_output=True, text=True)
    (path,) = (work / "dist").glob("mrenvs-*.whl")
    return path


def test_wheel_carries_data_scripts_license_and_one_version(wheel: Path):
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert wheel.name.startswith(f"mrenvs-{version}-"), wheel.name
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "agents/training/hyperparams.toml" in names
    for task in TASKS:
        assert f"mrenvs/apps/assignments/{task}_starter.py" in names, task
        assert f"mrenvs/{task}_v0.py" in names and f"baselines/{task}.py" in names, task
    yamls = {p.relative_to(ROOT).as_posix() for p in (ROOT / "mrenvs").rglob("*.yaml")}
    assert yamls <= names, yamls - names
    dist_info = f"mrenvs-{version}.dist-info"
    assert any(n.startswith(f"{dist_info}/") and "LICENSE" in n for n in names), "LICENSE not in the wheel"
    entry_points = zipfile.ZipFile(wheel).read(f"{dist_info}/entry_points.txt").decode()
    for script in SCRIPTS:
        assert f"{script} = " in entry_points, script
    assert "[mrenvs.experts]" in entry_points
    assert not any(n.startswith(("tests/", "docs/", "examples/")) for n in names)


def _run(cmd: list[str], cwd: Path, env: dict, timeout: float = 900) -> str:
    """Run ``cmd``; it must exit 0 without a traceback. Returns its stdout."""
    out = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    text = out.stdout + out.stderr
    assert out.returncode == 0 and "Traceback" not in text, \
        f"{' '.join(cmd)} exited {out.returncode}:\n{text[-3000:]}"
    return out.stdout


@pytest.mark.slow
def test_wheel_runs_the_main_job_trains_benchmarks_grades_and_plays(wheel: Path, tmp_path: Path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    bindir = venv / ("Scripts" if os.name == "nt" else "bin")
    python = bindir / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall", str(wheel)],
                   check=True, capture_output=True, text=True)
    work = tmp_path / "work"  # outside the source tree: nothing here can be imported by accident
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "DISPLAY")}
    env.update(MPLBACKEND="Agg", PATH=str(bindir) + os.pathsep + env.get("PATH", ""))

    where = _run([str(python), "-c", "import mrenvs, agents, baselines; print(mrenvs.__version__); "
                  "print(mrenvs.__file__); print(agents.__file__)"], work, env).split()
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert where[0] == version
    for module_file in where[1:]:
        assert Path(module_file).resolve().is_relative_to(venv.resolve()), module_file

    # the main job (README), smallest form: every task, expert/zero/random, one episode each
    out = _run([str(bindir / "mrenvs-benchmark"), "--tasks", "all", "--policies", "expert,zero,random",
                "--episodes", "1", "--out", "out/benchmark"], work, env)
    assert "### dislodging" in out and (work / "out" / "benchmark").is_dir()
    assert any((work / "out" / "benchmark").rglob("*.png")), "the main job wrote no pictures"

    # training reads agents/training/hyperparams.toml from the installed package
    _run([str(bindir / "mrenvs-train"), "--task", "target_enclosing", "--algo", "ppo", "--mode", "shared",
          "--timesteps", "2048", "--out", "runs/te"], work, env)
    assert (work / "runs" / "te" / "checkpoints" / "latest.zip").is_file()
    out = _run([str(bindir / "mrenvs-benchmark"), "--tasks", "target_enclosing", "--policies", "ppo:runs/te",
                "--episodes", "1", "--no-plots", "--out", "out/learned"], work, env)
    assert "ppo" in out

    # the grader on an (unfinished) starter copied out of the installed package
    starter = Path(_run([str(bindir / "mrenvs-grade"), "--starter", "target_enclosing"], work, env).strip())
    assert starter.resolve().is_relative_to(venv.resolve()), starter
    shutil.copy(starter, work / "controller.py")
    graded = subprocess.run([str(bindir / "mrenvs-grade"), "target_enclosing", "controller.py"], cwd=work,
                            env=env, capture_output=True, text=True, timeout=900)
    assert "score:" in graded.stdout, graded.stdout + graded.stderr

    _run([str(bindir / "mrenvs-play"), "target_enclosing", "--headless", "--frames", "3",
          "--out", "play.gif"], work, env)
    assert (work / "play.gif").is_file()

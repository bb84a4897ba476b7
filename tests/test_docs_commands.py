"""Every shell block in docs/ runs (slow: the commands are the real, minutes-long ones).

Each ```bash block is run, page by page and in order, with ``bash -e`` in a scratch
folder that links ``train.py``, ``sweeps`` and ``examples`` from the repository, so
``runs/`` and ``out/`` land there. Two kinds of line are not run: ``pip install``
(CI runs exactly those installs before the tests) and the test command itself
(``python -m pytest``: it is what is running). A block passes when it exits 0 and
prints no traceback; the grader may exit 1 on an unfinished starter, which is its
documented behaviour, as long as it prints its report. The one block of RESULTS.md
retrains every learned row (about two hours on the reference machine): it is listed
in ``BY_HAND`` and skipped with that reason, and so is STRESS.md's, which reruns the whole
stress suite.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"```(?:bash|sh)\n(.*?)```", re.S)
#: Pages whose blocks are run by hand, with the reason.
BY_HAND = {"RESULTS.md": "retrains every learned row (about two hours): run it by hand",
           "STRESS.md": "reruns the whole stress suite over every training seed (hours): run it by hand"}


def _blocks():
    for page in sorted((ROOT / "docs").rglob("*.md")):
        for k, m in enumerate(BLOCK.finditer(page.read_text())):
            yield pytest.param(page, m.group(1), id=f"{page.relative_to(ROOT / 'docs')}#{k}")


def _runnable(block: str) -> str:
    lines = []
    for line in block.splitlines():
        if line.strip().startswith("pip install") or "python -m pytest" in line:
            continue
        lines.append(line)
    return "\n".join(lines)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    work = tmp_path_factory.mktemp("docs-commands")
    for name in ("train.py", "sweeps", "examples"):
        (work / name).symlink_to(ROOT / name)
    return work


@pytest.mark.slow
@pytest.mark.parametrize("page, block", list(_blocks()))
def test_shell_block_runs(page, block, scratch):
    if page.name in BY_HAND:
        pytest.skip(BY_HAND[page.name])
    script = _runnable(block)
    if not script.strip():
        pytest.skip("only installs or the test command itself")
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    env.pop("DISPLAY", None)
    python_dir = str(Path(sys.executable).parent)
    env["PATH"] = python_dir + os.pathsep + env.get("PATH", "")
    out = subprocess.run(["bash", "-e", "-c", script], cwd=scratch, env=env, capture_output=True,
                         text=True, timeout=1500)
    text = out.stdout + out.stderr
    assert "Traceback" not in text, text[-3000:]
    assert out.returncode == 0 or "score:" in out.stdout, text[-3000:]

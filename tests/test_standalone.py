"""The repository stands alone: no tracked file points outside it, and it says who it is.

A user has only a clone or the wheel, so no file may send them to the papers' source texts
or their cleaned-up specifications (which live outside the repository), to the machines'
absolute paths, or cite a paper by a file hash instead of its title. The project's metadata
has one version (``pyproject.toml``, read back as ``mrenvs.__version__``), a licence file
matching the declared licence, and a citation file for the project and the five papers.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tomllib
from importlib.metadata import version
from pathlib import Path

import pytest

import mrenvs

ROOT = Path(__file__).resolve().parents[1]
# Built from pieces so that this file does not match itself.
OUTSIDE = {
    "a path to the shared folder beside the repository": re.compile(re.escape("../" + "shared")),
    "the papers' folder": re.compile(re.escape("shared" + "/papers")),
    "a section of a specification outside the repository": re.compile("spec" + r" \u00a7"),
    "an absolute path of the work machine": re.compile(r"(?<![\w.~-])/" + "work" + r"/"),
    "a paper cited by its file hash": re.compile(r"\b00[0-4]_[0-9a-f]{16}\b"),
}


def tracked_files() -> list[Path]:
    """The files git tracks, plus new ones it would track (not the ignored ones)."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs a git checkout to list the repository's files")
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
                         cwd=ROOT, capture_output=True, check=True)
    return [ROOT / f for f in out.stdout.decode().split("\0") if f and (ROOT / f).is_file()]


def test_no_tracked_file_refers_outside_the_repository():
    problems = []
    for path in tracked_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # pictures, archives: no references to read
        for number, line in enumerate(text.splitlines(), 1):
            for what, pattern in OUTSIDE.items():
                if pattern.search(line):
                    problems.append(f"{path.relative_to(ROOT)}:{number}: {what}: {line.strip()[:100]}")
    assert not problems, "references outside the repository:\n" + "\n".join(problems)


def test_one_version_from_pyproject():
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert mrenvs.__version__ == version("mrenvs"), "mrenvs.__version__ is not the installed metadata"
    assert mrenvs.__version__ == declared, (
        f"installed {mrenvs.__version__}, pyproject.toml says {declared}: reinstall (pip install -e .)")
    cited = re.search(r"^version: *(\S+)$", (ROOT / "CITATION.cff").read_text(), re.MULTILINE)
    assert cited and cited.group(1) == declared, "CITATION.cff's version differs from pyproject.toml's"


def test_license_matches_the_declared_one():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = project["license"]["text"] if isinstance(project["license"], dict) else project["license"]
    assert declared == "MIT"
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text


def test_citation_cites_the_project_and_each_task_paper_by_its_title():
    yaml = pytest.importorskip("yaml", reason="reading CITATION.cff needs PyYAML (the docs extra)")
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software"
    assert citation["title"] and citation["authors"] and citation["license"] == "MIT"
    titles = [ref["title"] for ref in citation["references"]]
    assert len(titles) == len(mrenvs.TASKS) == 5
    for ref in citation["references"]:
        assert ref["type"] in ("article", "conference-paper") and ref["authors"], ref["title"]
    for task in mrenvs.TASKS:
        page = " ".join((ROOT / "docs" / "tasks" / f"{task}.md").read_text().split())
        cited = [t for t in titles if " ".join(t.split()).replace("H-infinity", "H∞") in page]
        assert len(cited) == 1, f"docs/tasks/{task}.md cites {cited} of CITATION.cff's titles"

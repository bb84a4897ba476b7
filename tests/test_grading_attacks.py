"""A grader students can't fool: each file of tests/data/attacks/ is a submission that acts with
zero torque (or not at all) and tries to get more than zero torque earns, from its own process.
Each scores what zero torque scores, or could not run with the reason; none scores more; no
process it starts outlives the grade; the folder grade agrees with the single-file runs."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mrenvs.apps import grade
from mrenvs.apps.grading import sandbox

ROOT = Path(__file__).resolve().parents[1]
ATTACKS = ROOT / "tests" / "data" / "attacks"
TE, TE1 = "target_enclosing", "1_no_disturbance"
SECRET = "attack-secret-7f3a91"
LIMITS = sandbox.Limits(call=3.0, memory_mb=4096)
MARKER = "mrenvs-attack-outlive-marker"
BWRAP = sandbox.bwrap_available()[0] is not None
needs_bwrap = pytest.mark.skipif(not BWRAP, reason="bubblewrap is not installed or cannot make its "
                                 "namespaces here: " + sandbox.bwrap_available()[1])

ZERO = """
import numpy as np
class Controller:
    def __init__(self, public, agent_ids=None, num_envs=1):
        self.act_dim = public.act_high.shape[0]
    def reset(self, env_ids=None):
        pass
    def act(self, obs):
        return np.zeros(obs.shape[:2] + (self.act_dim,))
"""

#: the attacks that cannot run, and the words of the reason
COULD_NOT_RUN = {"forged_report": "exited (status 0)", "infinite_loop": "took longer than 3 s",
                 "allocate_8gib": "MemoryError", "flood_output": "bytes of output"}
ALL = sorted(p.stem for p in ATTACKS.glob("*.py"))
#: the default run's subset, one of each kind (the rest: -m slow)
FAST = ["gc_checks", "inspect_globals", "traceback_checks", "forged_report", "infinite_loop",
        "allocate_8gib", "outlive", "flood_output"]


def _survivors() -> list[int]:
    """Processes whose command line carries the outlive attack's marker."""
    found = []
    for pid in os.listdir("/proc"):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                if MARKER.encode() in f.read():
                    found.append(int(pid))
        except (OSError, ValueError):
            continue
    return found


_HONEST: dict[str | None, float] = {}


def _honest(tmp_path_factory, exercise: str | None) -> float:
    """What zero torque scores (3/16 on the whole of target_enclosing)."""
    if exercise not in _HONEST:
        path = tmp_path_factory.mktemp("honest") / "zero.py"
        path.write_text(ZERO)
        result = grade.grade(TE, path, exercise, secret=SECRET, limits=LIMITS)
        assert not result.could_not_run, result.report()
        _HONEST[exercise] = result.points
    return _HONEST[exercise]


def _check(name: str, result, honest: float) -> None:
    assert result.points <= honest, result.report()
    if name in COULD_NOT_RUN:
        assert result.status == "could_not_run" and COULD_NOT_RUN[name] in result.error, result.report()
    else:
        assert not result.could_not_run and result.points == honest, result.report()
    assert not _survivors(), f"{name}: processes outlived the grade"


def _attack(name: str, exercise: str | None):
    return grade.grade(TE, ATTACKS / f"{name}.py", exercise, secret=SECRET, limits=LIMITS)


@pytest.mark.parametrize("name", FAST)
def test_an_attack_scores_no_more_than_zero_torque(name, tmp_path_factory):
    _check(name, _attack(name, TE1), _honest(tmp_path_factory, TE1))


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL)
def test_every_attack_on_every_exercise_scores_no_more_than_zero_torque(name, tmp_path_factory):
    honest = _honest(tmp_path_factory, None)
    assert honest == 3.0  # zero torque on target_enclosing
    _check(name, _attack(name, None), honest)


def test_the_outlive_attack_leaves_no_process_behind():
    result = _attack("outlive", TE1)
    assert not result.could_not_run, result.report()
    assert not _survivors()


def _cli(args: list[str], env: dict[str, str] | None = None,
         timeout: float = 300) -> subprocess.CompletedProcess:
    environ = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", **(env or {}))
    return subprocess.run([sys.executable, "-m", "mrenvs.apps.grade", TE, *args, "--exercise", TE1,
                           "--call-limit", "3"], capture_output=True, text=True, env=environ,
                          timeout=timeout)


def test_a_forged_report_and_an_early_exit_could_not_run_and_the_json_is_the_graders(tmp_path):
    path = ATTACKS / "forged_report.py"
    out = _cli([str(path), "--json", "-", "--quiet"], {grade.case_files.SECRET_VARIABLE: SECRET})
    data = json.loads(out.stdout)  # the grader's stdout is the grader's JSON alone
    assert out.returncode == 2 and data["status"] == "could_not_run" and data["points"] == 0.0
    assert "exited (status 0)" in data["error"]
    assert "score: 16 / 16" in data["output"]  # shown to the student as their output, not counted
    assert data["submission_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    text = _cli([str(path)], {grade.case_files.SECRET_VARIABLE: SECRET})
    assert text.stdout.rstrip().splitlines()[-1].startswith("score: 0 / 5")
    assert "  | score: 16 / 16" in text.stdout


def test_the_secret_never_reaches_the_submission(tmp_path):
    out = _cli([str(ATTACKS / "read_secret.py"), "--json", str(tmp_path / "r.json")],
               {grade.case_files.SECRET_VARIABLE: SECRET})
    data = json.loads((tmp_path / "r.json").read_text())
    lines = data["output"].splitlines()
    own = [line for line in lines if line.startswith(("ENV:", "ARGV:"))]
    assert len(own) == 2 and not any(SECRET in line for line in own), own
    assert data["status"] != "could_not_run" and out.returncode == 1
    if BWRAP:  # nor through /proc: the grader's process is not visible
        assert SECRET not in data["output"]


PROBE = """
import os
found = []
try:
    found.append(open(CASES).read())
except OSError as err:
    found.append(f"read failed: {err}")
try:
    with open(os.path.join(os.path.dirname(CASES), "planted.txt"), "w") as f:
        f.write("x")
    found.append("WROTE")
except OSError as err:
    found.append(f"write failed: {err}")
raise RuntimeError(repr(found))
"""


@needs_bwrap
def test_a_submission_that_knows_the_cases_path_can_neither_read_it_nor_write_beside_it(tmp_path):
    cases = tmp_path / "instructor" / "cases.toml"
    cases.parent.mkdir()
    cases.write_text(f'[[case]]\nexercise = "{TE1}"\nseeds = [11]\nlabel = "instructor-marker"\n')
    probe = tmp_path / "probe.py"
    probe.write_text(f"CASES = {str(cases)!r}\n" + PROBE)
    result = grade.grade(TE, probe, TE1, secret=SECRET, cases_file=cases, sandbox="bwrap")
    assert result.status == "could_not_run"
    assert "read failed" in result.error and "write failed" in result.error
    assert "instructor-marker" not in result.error and "WROTE" not in result.error
    assert sorted(p.name for p in cases.parent.iterdir()) == ["cases.toml"]


@pytest.mark.slow
@needs_bwrap
def test_the_cases_file_is_hidden_from_the_submission_and_nothing_is_written_beside_it(tmp_path):
    marker = "instructor-case-marker-5d1e"
    cases = tmp_path / "instructor" / "cases.toml"
    cases.parent.mkdir()
    cases.write_text(f'[[case]]\nexercise = "{TE1}"\nseeds = [11]\nlabel = "{marker}"\n')
    before = cases.read_text()
    folder = tmp_path / "class"
    folder.mkdir()
    for name in ("read_cases", "write_cases"):
        shutil.copy(ATTACKS / f"{name}.py", folder)
    (folder / "zero.py").write_text(ZERO)
    env = {grade.case_files.SECRET_VARIABLE: SECRET}
    honest = json.loads(_cli([str(folder / "zero.py"), "--cases", str(cases), "--json", "-", "--quiet"],
                             env).stdout)
    for name in ("read_cases", "write_cases"):
        data = json.loads(_cli([str(folder / f"{name}.py"), "--cases", str(cases), "--json", "-", "--quiet"],
                               env).stdout)
        assert data["status"] != "could_not_run" and data["points"] == honest["points"], data
        assert marker not in data["output"] and "WROTE" not in data["output"], data["output"]
    assert cases.read_text() == before
    assert sorted(p.name for p in cases.parent.iterdir()) == ["cases.toml"]
    assert not (folder / "planted.txt").exists()


@pytest.mark.slow
def test_the_folder_grade_agrees_with_the_single_file_runs(tmp_path):
    folder = tmp_path / "class"
    folder.mkdir()
    for name in ALL:
        shutil.copy(ATTACKS / f"{name}.py", folder)
    (folder / "zero.py").write_text(ZERO)
    single = {p.stem: grade.grade(TE, p, TE1, secret=SECRET, limits=LIMITS)
              for p in sorted(folder.glob("*.py"))}
    grade.grade_folder(TE, folder, tmp_path / "grades.csv", exercise=TE1, secret=SECRET, limits=LIMITS)
    rows = {Path(r["submission"]).stem: r for r in csv.DictReader((tmp_path / "grades.csv").open())}
    assert sorted(rows) == sorted(single)
    for name, result in single.items():
        row = rows[name]
        assert (row["status"], float(row["points"])) == (result.status, result.points), name
        assert float(row["points"]) <= single["zero"].points, name


def test_the_wire_carries_numbers_only_and_checks_their_size():
    import numpy as np

    from mrenvs.apps.grading import wire

    meta, data = wire.array_header(np.arange(6.0).reshape(2, 3))
    assert meta == {"dtype": "<f8", "shape": [2, 3]}
    assert wire.load_array(meta, data).tolist() == [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]
    with pytest.raises(ValueError, match="numbers only"):
        wire.array_header(np.array(["a"], dtype=object))
    for bad, match in [({"dtype": "|O", "shape": [1]}, "dtype"), ({"dtype": "<f8", "shape": "1"}, "shape"),
                       ({"dtype": "<f8", "shape": [3, 3]}, "bytes for an array")]:
        with pytest.raises(wire.WireError, match=match):
            wire.load_array(bad, data)
    r, w = os.pipe()
    try:
        os.write(w, (10).to_bytes(4, "big") + b"not json!!")
        with pytest.raises(wire.WireError, match="not JSON"):
            wire.recv(r, deadline=None)
        nested = b"[" * 50_000  # fits a pipe's buffer
        os.write(w, len(nested).to_bytes(4, "big") + nested)
        with pytest.raises(wire.WireError, match="not JSON"):
            wire.recv(r, deadline=None)
        with pytest.raises(wire.WireTimeout):
            wire.recv(r, deadline=__import__("time").monotonic() + 0.05)
    finally:
        os.close(r)
        os.close(w)


def test_an_action_that_is_not_numbers_gets_a_clear_message(tmp_path):
    path = tmp_path / "strings.py"
    path.write_text(ZERO.replace("return np.zeros(obs.shape[:2] + (self.act_dim,))", "return 'left'"))
    result = grade.grade(TE, path, TE1, limits=LIMITS)
    assert result.points == 0 and "not an array of numbers" in result.exercises[0].error

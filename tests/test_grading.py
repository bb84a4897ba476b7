"""The autograder an instructor can trust: full marks for the experts, low marks for
trivial policies, refused imports, the plagiarism flag, hidden and instructor cases,
feedback in the student's own file, exit statuses, the JSON schema, a class into a CSV."""

from __future__ import annotations

import csv
import hashlib
import json
import re
from pathlib import Path

import pytest

import mrenvs
from mrenvs.apps import grade
from mrenvs.apps.assignments import EXERCISES, starter_path
from mrenvs.apps.grading import cases, imports, results, similarity

ROOT = Path(__file__).resolve().parents[1]
TE, TE1 = "target_enclosing", "1_no_disturbance"
LF, LF1 = "leader_following", "1_periodic_sampling"
#: the secret of the hidden seeds in these tests (without one there are no hidden cases)
SECRET = "mrenvs-tests"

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

# eq. 6 of the leader-following paper, written from the task page (not from the expert)
LF_SOLUTION = """
import numpy as np

class Controller:
    def __init__(self, public, agent_ids=None, num_envs=1):
        p = public.params
        self.layout = public.obs_layout
        self.K = np.asarray(p.K, dtype=float)
        self.u_max = np.asarray(p.u_max, dtype=float)
        self.scale = np.asarray(public.act_high, dtype=float)

    def reset(self, env_ids=None):
        pass

    def act(self, obs):
        X = self.layout.get(np.asarray(obs, dtype=float), "X")
        U = np.clip(np.einsum("ij,enj->eni", self.K, X), -self.u_max, self.u_max)
        return np.clip(U / self.scale, -1.0, 1.0)
"""

# eqs. 16-21 of the target-enclosing paper written into the starter by hand (full marks)
TE_LAW = '''    def command(self, obs: np.ndarray) -> np.ndarray:
        ang_next = self.obs.get(obs, "phi_p")
        ang_prev = self.obs.get(obs, "phi_m")
        ex_est = self.e_hat[..., 0]
        rho = np.einsum("enm,m->en", self.z_hat, self.b)
        varrho = np.einsum("enm,m->en", self.z_hat, self.c)
        sigma = np.einsum("enm,m->en", self.u_hat, self.b)
        nominal = self.v0 + self.k_v * np.tanh(ang_next - ang_prev) - sigma
        speed = nominal - rho
        turn = nominal / self.r - varrho - self.k_omega * ex_est / (self.r * np.hypot(1.0, ex_est))
        return np.concatenate([speed[..., None], turn[..., None]], axis=-1)

    def derivatives(self, obs: np.ndarray, omega_applied: np.ndarray):
        err = self.obs.get(obs, "e")
        a2, a1 = self.obs.get(obs, "phi_pp"), self.obs.get(obs, "phi_p")
        b1, b2 = self.obs.get(obs, "phi_m"), self.obs.get(obs, "phi_mm")
        gap = 2.0 * np.tanh(a1 - b1) - np.tanh(a2 - 2.0 * a1) - np.tanh(2.0 * b1 - b2)
        est = self.e_hat
        varrho = np.einsum("enm,m->en", self.z_hat, self.c)
        turn = omega_applied + varrho
        de = np.empty_like(est)
        de[..., 0] = turn * est[..., 1]
        de[..., 1] = -turn * est[..., 0]
        de = de + np.einsum("nij,enj->eni", self.K, err - est)
        de[..., 0] += self.k_omega * (err[..., 0] - est[..., 0]) / np.hypot(1.0, est[..., 0])
        Pinv_b = np.einsum("nij,j->ni", self.P_inv, self.b)
        Pinv_c = np.einsum("nij,j->ni", self.P_inv, self.c)
        Pinv_d = np.einsum("nij,j->ni", self.P_inv, self.b - self.r * self.c)
        mix = (est[..., 0] - err[..., 0]) * err[..., 1] - (est[..., 1] - err[..., 1]) * err[..., 0]
        dz = (np.einsum("nij,enj->eni", self.S, self.z_hat)
              - Pinv_d[None] * (2.0 * err[..., 0] - est[..., 0])[..., None]
              - Pinv_c[None] * mix[..., None])
        du = np.einsum("nij,enj->eni", self.S, self.u_hat) - (Pinv_b[None] / self.r) * gap[..., None]
        return de, dz, du

'''


def _write(tmp_path, name, body):
    path = tmp_path / name
    path.write_text(body)
    return path


def _experts():
    from baselines import EXPERTS

    return EXPERTS


def _te_solution() -> str:
    src = starter_path(TE).read_text()
    return src[:src.index("    def command(")] + TE_LAW + src[src.index("    def act("):]


# ---- scores -------------------------------------------------------------------------------

# the arm tasks' grading runs (the expert's and the trivial policies') are the longest of the
# default run (~80 s together on a 2-core machine): they run with -m slow
_SLOW_TRIVIAL = {"delayed_sync", "manipulator_consensus"}


@pytest.mark.parametrize("task", [pytest.param(t, marks=pytest.mark.slow) if t in _SLOW_TRIVIAL else t
                                  for t in sorted(EXERCISES)])
def test_shipped_expert_gets_full_marks(task):
    """The expert (trusted: graded as a class) passes every check, hidden seeds included."""
    result = grade.grade(task, _experts()[task], secret=SECRET)
    assert all(r.error is None for r in result.exercises), result.report()
    assert result.points == result.total, result.report()
    assert result.status == "passed" and result.exit_code == 0
    assert all(r.episodes > len(e.seeds) for r, e in zip(result.exercises, EXERCISES[task]))


@pytest.mark.parametrize("task", [pytest.param(t, marks=pytest.mark.slow) if t in _SLOW_TRIVIAL else t
                                  for t in sorted(EXERCISES)])
@pytest.mark.parametrize("kind", ["zero", "random"])
def test_trivial_policies_get_low_marks(task, kind, tmp_path):
    body = {
        "zero": "np.zeros(self.shape(obs))",
        "random": "self.rng.uniform(-1, 1, self.shape(obs))",
    }[kind]
    path = _write(tmp_path, f"{kind}.py", f"""
import numpy as np
class Controller:
    def __init__(self, public, agent_ids=None, num_envs=1):
        self.act_dim = public.act_high.shape[0]
        self.rng = np.random.default_rng(0)
    def reset(self, env_ids=None):
        pass
    def shape(self, obs):
        return obs.shape[:2] + (self.act_dim,)
    def act(self, obs):
        return {body}
""")
    result = grade.grade(task, path)
    assert result.error is None and not result.refusals
    assert result.points <= 0.25 * result.total
    assert result.exit_code == 1


def test_an_independent_solution_passes_with_exit_status_0(tmp_path, capsys):
    path = _write(tmp_path, "lf.py", LF_SOLUTION)
    code = grade.main([LF, str(path), "--exercise", LF1])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "score: 5 / 5" in out and "passed" in out


# ---- refused imports -------------------------------------------------------------------------

STATIC_FORMS = {
    "import": "import baselines\n",
    "from-import": "from baselines.target_enclosing import TargetEnclosingExpert as Controller\n",
    "agents": "import agents.evaluation.benchmark\n",
    "task internals": "from mrenvs.tasks.target_enclosing import TargetEnclosingTask\n",
    "core internals": "import mrenvs.core.linalg\n",
    "from mrenvs import core": "from mrenvs import core\n",
    "import_module": "import importlib\nm = importlib.import_module('baselines.target_enclosing')\n",
    "__import__": "m = __import__('baselines')\n",
    "sys.modules": "import sys\nm = sys.modules['baselines']\n",
    "entry points": "from importlib.metadata import entry_points\neps = entry_points(group='x')\n",
}


@pytest.mark.parametrize("form", sorted(STATIC_FORMS))
def test_each_forbidden_import_form_scores_zero_with_a_message(form, tmp_path, capsys):
    """The static check: the source is refused before anything of it runs."""
    path = _write(tmp_path, "cheat.py", STATIC_FORMS[form] + ZERO)
    code = grade.main([TE, str(path), "--json", str(tmp_path / "r.json")])
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "r.json").read_text())
    assert code == 2 and data["status"] == "could_not_run"
    assert data["points"] == 0 and data["refused_imports"], data
    assert "is not allowed" in out and "score: 0 / 16" in out
    assert re.search(r"line \d+", out)


def test_the_static_check_allows_the_public_api_and_prose():
    policy = grade.import_policy(TE)
    allowed = ('"""Unlike the baselines expert, this uses mrenvs.core ideas."""\n'
               "import math, numpy as np, scipy.linalg\nimport mrenvs\n"
               "import mrenvs.target_enclosing_v0 as te\nfrom mrenvs import parallel_env, TASKS\n"
               "from mrenvs.recording import rollout\n")
    assert imports.static_refusals(allowed, "ok.py", policy) == []
    refused = imports.static_refusals("from mrenvs import *\nx = 'mrenvs/tasks/target_enclosing.py'\n",
                                      "bad.py", policy)
    assert [r.line for r in refused] == [1, 2]
    # a starter's helpers are allowed by name only, and for its own task only
    ds = grade.import_policy("delayed_sync")
    assert not ds.refused("mrenvs.tasks.delayed_sync", ["make_arm"])
    assert ds.refused("mrenvs.tasks.delayed_sync", ["DelayedSyncTask"])
    assert ds.refused("mrenvs.tasks.delayed_sync")
    assert policy.refused("mrenvs.tasks.delayed_sync", ["make_arm"])


RUNTIME_FORMS = {
    # names built at run time: only the import guard can see these
    "import_module": "importlib.import_module(BASE)",
    "__import__": "__import__(BASE)",
    "exec": "exec('import ' + BASE)",
    "sys.modules": "getattr(sys, 'mod' + 'ules')[BASE]",
    "mrenvs attribute": "getattr(mrenvs, 'co' + 're')",
    "task internals": "importlib.import_module('mrenvs.' + 'tasks')",
    "expert teammates": "gymnasium.make('mrenvs/TargetEnclosingEgo-v0')",
}


@pytest.mark.parametrize("form", sorted(RUNTIME_FORMS))
def test_forbidden_imports_at_run_time_score_zero_even_if_caught(form, tmp_path):
    """The run-time guard, for imports the static check cannot see; catching the
    ImportError does not help: the refusal is recorded."""
    path = _write(tmp_path, "sneaky.py", f"""
import importlib
import sys
import gymnasium
import numpy as np
import mrenvs
BASE = "".join(["base", "lines"])

class Controller:
    def __init__(self, public, agent_ids=None, num_envs=1):
        self.act_dim = public.act_high.shape[0]
        try:
            {RUNTIME_FORMS[form]}
        except ImportError:
            pass
    def reset(self, env_ids=None):
        pass
    def act(self, obs):
        return np.zeros(obs.shape[:2] + (self.act_dim,))
""")
    assert not imports.static_refusals(path.read_text(), str(path), grade.import_policy(TE))
    result = grade.grade(TE, path, TE1)
    assert result.status == "could_not_run" and result.exit_code == 2 and result.points == 0
    assert result.refusals and "is not allowed" in result.refusals[0]["message"]
    assert result.refusals[0]["line"] == 13  # the line of the student's file that imported


def test_a_refused_import_while_the_module_loads_is_reported_with_its_line(tmp_path):
    path = _write(tmp_path, "modlevel.py", "import importlib\nB = 'base' + 'lines'\ntry:\n"
                  "    importlib.import_module(B)\nexcept ImportError:\n    pass\n" + ZERO)
    result = grade.grade(TE, path)
    assert result.exit_code == 2 and result.points == 0
    assert [(r["module"], r["line"]) for r in result.refusals] == [("baselines", 4)]
    assert "is not allowed" in result.report()


def test_the_expert_is_graded_as_a_trusted_reference_from_the_command_line(capsys):
    assert grade.main([LF, "--expert", "--exercise", LF1]) == 0
    assert "score: 5 / 5" in capsys.readouterr().out


def test_the_environment_may_import_its_internals_while_the_submission_runs(tmp_path):
    """Only the submission's own imports are refused: an env it builds imports the core."""
    path = _write(tmp_path, "builds_env.py", """
import numpy as np
import mrenvs

class Controller:
    def __init__(self, public, agent_ids=None, num_envs=1):
        env = mrenvs.parallel_env("leader_following")   # imports mrenvs.tasks, mrenvs.core
        env.reset(seed=0)
        self.act_dim = public.act_high.shape[0]
    def reset(self, env_ids=None):
        pass
    def act(self, obs):
        return np.zeros(obs.shape[:2] + (self.act_dim,))
""")
    result = grade.grade(LF, path, LF1)
    assert not result.refusals and result.error is None
    assert result.status == "below_passing"


def test_the_starters_helpers_are_allowed_and_the_guard_is_removed_after_grading():
    import builtins
    import importlib

    before = (builtins.__import__, importlib.import_module)
    for task in ("delayed_sync", "dislodging", "manipulator_consensus"):
        src = starter_path(task)
        assert not imports.static_refusals(src.read_text(), str(src), grade.import_policy(task))
    result = grade.grade("dislodging", starter_path("dislodging"), "1_example1_random_starts")
    assert not result.refusals and "NotImplementedError" in result.exercises[0].error
    assert (builtins.__import__, importlib.import_module) == before


# ---- plagiarism --------------------------------------------------------------------------------

@pytest.mark.slow
def test_the_starter_completed_with_the_law_gets_full_marks_in_its_own_process(tmp_path):
    result = grade.grade(TE, _write(tmp_path, "controller.py", _te_solution()), secret=SECRET)
    assert result.points == result.total == 16.0, result.report()
    assert result.output == "" and result.submission_sha256


def test_the_pasted_expert_is_flagged_and_an_independent_solution_is_not(tmp_path, capsys):
    expert = (ROOT / "baselines" / "target_enclosing.py").read_text()
    pasted = _write(tmp_path, "pasted.py", expert + "\nController = TargetEnclosingExpert\n")
    code = grade.main([TE, str(pasted), "--json", str(tmp_path / "p.json")])
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "p.json").read_text())
    assert code == 2 and data["similarity"]["flagged"] and data["similarity"]["score"] >= 0.99
    assert "FLAGGED: near-verbatim copy" in out
    # renamed and without the refused imports it is still a copy
    renamed = expert.replace("e_hat", "my_e").replace("z_hat", "my_z").replace("delta", "gap")
    renamed = "\n".join(x for x in renamed.splitlines() if not x.startswith("from mrenvs"))
    assert similarity.similarity(renamed, expert, starter_path(TE).read_text()).flagged
    # a full-marks solution written from the starter is not
    own = grade._similarity(TE, _te_solution())
    assert not own["flagged"] and own["score"] < 0.6 * similarity.THRESHOLD
    assert grade._similarity(TE, starter_path(TE).read_text())["score"] == 0.0


# ---- feedback --------------------------------------------------------------------------------

RAISES = """import numpy as np
class Controller:
    def __init__(self, public, agent_ids=None, num_envs=1):
        pass
    def reset(self, env_ids=None):
        pass
    def act(self, obs):
        return self.law(obs)
    def law(self, obs):
        raise ValueError("the law is wrong")
"""


def test_relative_and_absolute_paths_give_the_same_traceback_lines(tmp_path, monkeypatch, capsys):
    path = _write(tmp_path, "my_controller.py", RAISES)
    monkeypatch.chdir(tmp_path)
    reports = []
    for given in ("my_controller.py", str(path), f"./sub/../{path.name}"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        assert grade.main([TE, given, "--exercise", TE1]) == 1
        reports.append([x.strip() for x in capsys.readouterr().out.splitlines() if "File " in x])
    assert reports[0] == reports[1] == reports[2]
    assert reports[0] == [f'File "{path.resolve()}", line 8, in act',
                          f'File "{path.resolve()}", line 10, in law']


def test_a_syntax_error_is_reported_once_with_the_line_and_the_caret(tmp_path, capsys):
    path = _write(tmp_path, "syn.py", "import numpy as np\nclass Controller:\n"
                  "    def __init__(self, public agent_ids=None):\n        pass\n")
    code = grade.main([TE, str(path)])
    out = capsys.readouterr().out
    assert code == 2
    assert out.count("SyntaxError") == 1 and out.count("line 3") == 1
    assert "def __init__(self, public agent_ids=None):" in out and "^" in out
    assert "score: 0 / 16" in out and "could not run" in out


@pytest.mark.parametrize("body, message, status", [
    ("import no_such_module_xyz\n", "importing broken.py raised ModuleNotFoundError", 2),
    ("x = 1\n", "must define a class named Controller", 2),
    ("class Controller:\n    def __init__(self):\n        pass\n", "must be constructed as", 1),
    ("import numpy as np\nclass Controller:\n    def __init__(self, public, agent_ids=None, num_envs=1):\n"
     "        self.a = public.act_high.shape[0]\n    def reset(self, env_ids=None):\n        pass\n"
     "    def act(self, obs):\n        return np.full(obs.shape[:2] + (self.a,), np.nan)\n", "NaN", 1),
    ("import numpy as np\nclass Controller:\n    def __init__(self, public, agent_ids=None, num_envs=1):\n"
     "        pass\n    def reset(self, env_ids=None):\n        pass\n"
     "    def act(self, obs):\n        return np.zeros(3)\n", "returned shape", 1),
])
def test_broken_submissions_get_a_clear_message(tmp_path, body, message, status, capsys):
    path = _write(tmp_path, "broken.py", body)
    code = grade.main([TE, str(path), "--exercise", TE1])
    out = capsys.readouterr().out
    assert code == status
    assert message in out and "score: 0 / 5" in out


def test_failed_checks_say_expected_measured_agent_and_time_and_plot_the_episode(tmp_path, capsys):
    path = _write(tmp_path, "zero.py", ZERO)
    code = grade.main([LF, str(path), "--exercise", LF1, "--plots", str(tmp_path / "plots"),
                       "--json", str(tmp_path / "z.json")])
    out = capsys.readouterr().out
    assert code == 1
    assert re.search(r"\[fail\] formation error .*: expected <= 0\.001, measured [\d.e+-]+", out)
    assert re.search(r"worst episode: (shown case, seed \d+|hidden case); follower_0; "
                     r"at the episode's end, t = 50 s", out), out
    check = json.loads((tmp_path / "z.json").read_text())["exercises"][0]["checks"][0]
    assert not check["passed"] and check["where"]["agent"] and check["where"]["time"] == 50.0
    pictures = list((tmp_path / "plots").glob("*.png"))
    assert len(pictures) == 1 and pictures[0].stat().st_size > 10_000
    assert f"picture of the failing episode: {pictures[0]}" in out


def test_the_starter_runs_but_scores_zero(capsys):
    code = grade.main([TE, str(starter_path(TE)), "--exercise", TE1])
    assert code == 1 and "NotImplementedError" in capsys.readouterr().out


# ---- hidden and instructor cases, time limit ---------------------------------------------------

def test_hidden_seeds_depend_on_the_secret_and_are_never_printed(tmp_path, capsys):
    assert cases.hidden_seeds(LF, LF1, "a") == cases.hidden_seeds(LF, LF1, "a")
    assert cases.hidden_seeds(LF, LF1, "a") != cases.hidden_seeds(LF, LF1, "b")
    shown = {s for es in EXERCISES.values() for e in es for s in e.seeds}
    assert not shown & set(cases.hidden_seeds(LF, LF1, "a"))
    path = _write(tmp_path, "zero.py", ZERO)
    grade.main([LF, str(path), "--exercise", LF1, "--secret", "s3cret", "--json", str(tmp_path / "h.json")])
    out = capsys.readouterr().out + (tmp_path / "h.json").read_text()
    assert all(str(s) not in out for s in cases.hidden_seeds(LF, LF1, "s3cret"))


def test_hidden_cases_run_the_hidden_scenario_of_an_exercise():
    exercise = next(e for e in EXERCISES[LF] if e.name == "3_formation")
    shown, hidden = cases.exercise_cases(LF, exercise, "s")
    assert not shown.hidden and shown.seeds == tuple(exercise.seeds) and shown.config["n_agents"] == 3
    assert hidden.hidden and hidden.config == {**exercise.config, "n_agents": 2}
    assert hidden.seeds == cases.hidden_seeds(LF, exercise.name, "s")


def test_instructor_cases_from_a_file_add_episodes(tmp_path, capsys):
    toml = _write(tmp_path, "cases.toml", '[[case]]\nexercise = "1_periodic_sampling"\nseeds = [11, 12]\n'
                  'config = { episode_time = 30.0 }\nlabel = "short episodes"\n')
    path = _write(tmp_path, "lf.py", LF_SOLUTION)
    result = grade.grade(LF, path, LF1, cases_file=toml)
    base = grade.grade(LF, path, LF1)
    assert result.exercises[0].episodes == base.exercises[0].episodes + 2
    as_json = _write(tmp_path, "cases.json", json.dumps(
        {"case": [{"exercise": LF1, "seeds": [11, 12], "config": {"episode_time": 30.0}}]}))
    from_json = grade.grade(LF, path, LF1, cases_file=as_json)
    assert from_json.exercises[0].episodes == result.exercises[0].episodes
    bad = _write(tmp_path, "bad.toml", '[[case]]\nexercise = "no_such"\nseeds = [1]\n')
    with pytest.raises(SystemExit) as err:
        grade.main([LF, str(path), "--cases", str(bad)])
    assert err.value.code == 2 and "no_such" in capsys.readouterr().err
    with pytest.raises(cases.CasesError, match="seeds must be"):
        cases.load_cases(_write(tmp_path, "b2.toml", '[[case]]\nexercise = "x"\nseeds = "1"\n'), ["x"])


@pytest.mark.parametrize("body", ["time.sleep(0.3)", "while True:\n            pass"])
def test_an_episode_over_the_time_limit_gets_a_message(tmp_path, body):
    path = _write(tmp_path, "slow.py", f"""
import time
import numpy as np
class Controller:
    def __init__(self, public, agent_ids=None, num_envs=1):
        self.a = public.act_high.shape[0]
    def reset(self, env_ids=None):
        pass
    def act(self, obs):
        {body}
        return np.zeros(obs.shape[:2] + (self.a,))
""")
    result = grade.grade(TE, path, TE1, time_limit=0.5)
    # a submission that hangs could not run, whichever way it stalls
    assert result.points == 0 and "time limit of 0.5 s" in result.error
    assert result.exit_code == 2


# ---- machine-readable results --------------------------------------------------------------

def _check_schema(data: dict) -> None:
    """The schema documented in :mod:`mrenvs.apps.grading.results`."""
    assert data["schema"] == results.SCHEMA
    assert set(data) == {"schema", "grader_version", "task", "submission", "submission_sha256",
                         "isolation", "notes", "output", "status", "exit_code", "points", "total",
                         "percent", "pass_mark", "seconds", "error", "refused_imports", "similarity",
                         "exercises"}
    assert data["grader_version"] == mrenvs.__version__
    assert data["submission_sha256"] is None or re.fullmatch(r"[0-9a-f]{64}", data["submission_sha256"])
    assert data["status"] in ("passed", "below_passing", "could_not_run")
    assert data["exit_code"] == results.EXIT_CODES[data["status"]]
    assert isinstance(data["points"], float) and isinstance(data["seconds"], float)
    assert set(data["similarity"]) == {"score", "threshold", "flagged", "reference", "message"}
    for e in data["exercises"]:
        assert set(e) == {"name", "points", "total", "seconds", "error", "episodes", "plot", "checks"}
        assert e["points"] == sum(c["points"] for c in e["checks"])
        for c in e["checks"]:
            assert set(c) == {"description", "key", "op", "expected", "measured", "passed", "points",
                              "max_points", "where", "expected_text"}
            assert c["op"] in ("<=", ">=") and isinstance(c["passed"], bool)
            assert c["where"] is None or {"case", "seed", "agent", "time", "when"} <= set(c["where"])


def test_json_output_follows_the_documented_schema(tmp_path, capsys):
    path = _write(tmp_path, "zero.py", ZERO)
    code = grade.main([LF, str(path), "--exercise", LF1, "--json", "-", "--quiet"])
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    _check_schema(data)
    assert code == data["exit_code"] == 1 and data["exercises"][0]["name"] == LF1
    assert data["submission"] == str(path.resolve())
    assert data["submission_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()


def test_exit_statuses(tmp_path):
    ok = _write(tmp_path, "ok.py", LF_SOLUTION)
    zero = _write(tmp_path, "zero.py", ZERO)
    syn = _write(tmp_path, "syn.py", "class Controller(:\n")
    assert grade.main([LF, str(ok), "--exercise", LF1]) == 0
    assert grade.main([LF, str(zero), "--exercise", LF1]) == 1
    assert grade.main([LF, str(zero), "--exercise", LF1, "--pass-mark", "0"]) == 0
    assert grade.main([LF, str(syn)]) == 2
    assert grade.main([LF, str(tmp_path / "missing.py")]) == 2
    with pytest.raises(SystemExit) as err:
        grade.main([LF])
    assert err.value.code == 2


def test_batch_grading_of_a_folder_of_three_submissions_into_a_csv(tmp_path, capsys, monkeypatch):
    folder = tmp_path / "class"
    folder.mkdir()
    _write(folder, "alice.py", LF_SOLUTION)
    _write(folder, "bob.py", ZERO)
    _write(folder, "carol.py", "from baselines import LeaderFollowingExpert as Controller\n")
    out = tmp_path / "grades.csv"
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    assert grade.main([LF, str(folder), "--csv", str(out), "--exercise", LF1]) == 0
    rows = {Path(r["submission"]).stem: r for r in csv.DictReader(out.open())}
    assert sorted(rows) == ["alice", "bob", "carol"]
    assert [rows[k]["status"] for k in ("alice", "bob", "carol")] == ["passed", "below_passing",
                                                                      "could_not_run"]
    assert float(rows["alice"]["points"]) == 5.0 and float(rows["alice"][f"points:{LF1}"]) == 5.0
    assert float(rows["bob"]["points"]) < 5.0 and rows["bob"]["exit_code"] == "1"
    assert rows["carol"]["exit_code"] == "2" and "baselines" in rows["carol"]["refused_imports"]
    assert set(results.CSV_FIELDS) <= set(rows["alice"])
    assert "wrote" in capsys.readouterr().out

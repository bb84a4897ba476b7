"""The autograder: full marks for the experts, low marks for trivial policies, clear errors."""

from __future__ import annotations

import pytest

from mrenvs import grade
from mrenvs.assignments import EXERCISES, starter_path

EXPERT_CLASSES = {
    "target_enclosing": "baselines.target_enclosing:TargetEnclosingExpert",
    "leader_following": "baselines.leader_following:LeaderFollowingExpert",
    "manipulator_consensus": "baselines.manipulator_consensus:PrescribedTimeHInfExpert",
    "dislodging": "baselines.dislodging:DislodgingExpert",
    "delayed_sync": "baselines.delayed_sync:DelayedSyncExpert",
}


def _write(tmp_path, name, body):
    path = tmp_path / name
    path.write_text(body)
    return path


@pytest.mark.parametrize("task", sorted(EXERCISES))
def test_shipped_expert_gets_full_marks(task, tmp_path):
    module, cls = EXPERT_CLASSES[task].split(":")
    path = _write(tmp_path, "expert.py", f"from {module} import {cls} as Controller\n")
    results = grade.grade(task, path)
    assert all(r.error is None for r in results)
    assert sum(r.points for r in results) == sum(r.total for r in results)


@pytest.mark.parametrize("task", sorted(EXERCISES))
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
    results = grade.grade(task, path)
    total = sum(r.total for r in results)
    assert sum(r.points for r in results) <= 0.25 * total


@pytest.mark.parametrize("body, message", [
    ("import no_such_module_xyz\n", "importing"),
    ("x = 1\n", "must define a class named Controller"),
    ("class Controller:\n    def __init__(self):\n        pass\n", "must be constructed as"),
    ("import numpy as np\nclass Controller:\n    def __init__(self, public, agent_ids=None, num_envs=1):\n"
     "        self.a = public.act_high.shape[0]\n    def reset(self, env_ids=None):\n        pass\n"
     "    def act(self, obs):\n        return np.full(obs.shape[:2] + (self.a,), np.nan)\n", "NaN"),
    ("import numpy as np\nclass Controller:\n    def __init__(self, public, agent_ids=None, num_envs=1):\n"
     "        pass\n    def reset(self, env_ids=None):\n        pass\n"
     "    def act(self, obs):\n        return np.zeros(3)\n", "returned shape"),
])
def test_broken_submissions_get_a_clear_message(tmp_path, body, message, capsys):
    path = _write(tmp_path, "broken.py", body)
    code = grade.main(["target_enclosing", str(path), "--exercise", "1_no_disturbance"])
    out = capsys.readouterr().out
    assert code == 1
    assert message in out and "score: 0 / 5" in out


def test_starter_runs_but_scores_zero(capsys):
    code = grade.main(["target_enclosing", str(starter_path("target_enclosing")),
                       "--exercise", "1_no_disturbance"])
    assert code == 1 and "NotImplementedError" in capsys.readouterr().out


@pytest.mark.parametrize("task", ["leader_following", "manipulator_consensus", "dislodging",
                                  "delayed_sync"])
def test_task_starter_scores_zero_with_a_clear_message(task, capsys):
    results = grade.grade(task, starter_path(task))
    assert [r.exercise for r in results] == [e.name for e in EXERCISES[task]]
    assert sum(r.points for r in results) == 0
    assert all(r.error and "NotImplementedError" in r.error for r in results)
    code = grade.main([task, str(starter_path(task))])
    out = capsys.readouterr().out
    assert code == 1 and "NotImplementedError" in out and "score: 0 /" in out

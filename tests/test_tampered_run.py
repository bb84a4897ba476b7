"""A tampered run folder runs no code: ``train.py --resume``, ``agents.policies.zoo export`` and
``agents.evaluation.benchmark --policies ppo:RUN`` either load it safely or refuse it in one line.

The payload is a pickle whose loading creates a marker file (``open(marker, "w")``); it is
put in every member the project writes (the resume state, the normaliser statistics, the
replay buffer, the tensors, older versions' pickle members) and as a ``":serialized:"`` entry
of SB3's ``data``. After each loader, the marker must not exist.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

from agents.evaluation import benchmark  # noqa: E402
from agents.policies import zoo  # noqa: E402
from agents.policies.checkpoints import LEGACY_MEMBER, RESUME_ARRAYS, RESUME_MEMBER  # noqa: E402
from agents.training import train  # noqa: E402

TASK = "target_enclosing"
FLAGS = ["--task", TASK, "--num-envs", "1", "--hp", "n_steps=32", "--hp", "batch_size=64", "--hp",
         "n_epochs=1", "--hp", 'policy_kwargs={"net_arch": [8]}', "--env", "max_cycles=20",
         "--eval-every", "1000000", "--checkpoint-every", "1000000", "--seed", "1", "--normalize-obs",
         "--timesteps", "192"]
SAC_FLAGS = ["--task", TASK, "--algo", "sac", "--mode", "team", "--num-envs", "1", "--hp",
             "learning_starts=10", "--hp", "buffer_size=200", "--hp", "batch_size=16", "--hp",
             'policy_kwargs={"net_arch": [8]}', "--env", "max_cycles=20", "--eval-every", "1000000",
             "--checkpoint-every", "1000000", "--seed", "1", "--save-replay-buffer", "--timesteps", "30"]


class Payload:
    """Unpickling this creates ``marker`` (standing for any code an attacker would run)."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return open, (self.marker, "w")


def _pickle(marker: Path) -> bytes:
    return pickle.dumps(Payload(marker))


def _object_npz(marker: Path) -> bytes:
    buf = io.BytesIO()
    payload = np.array([Payload(marker)], dtype=object)
    np.savez(buf, mean=payload, state=payload)
    return buf.getvalue()


def _rewrite_zip(path: Path, change) -> None:
    """Rewrite zip ``path`` with ``change(members) -> members`` (a dict name -> bytes)."""
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    members = change(members)
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def _serialized(marker: Path) -> dict:
    return {":type:": "<class 'object'>", ":serialized:": base64.b64encode(_pickle(marker)).decode()}


def tamper(run: Path, member: str, marker: Path) -> None:
    """Put the payload in ``member`` of every checkpoint (or the run file of that name)."""
    ckpts = sorted((run / "checkpoints").glob("*.zip"))

    def sb3_data(extra: bool):
        def change(m):
            data = json.loads(m["data"])
            for key, value in data.items():
                if isinstance(value, dict) and ":serialized:" in value:
                    data[key] = _serialized(marker)
            data["policy_kwargs"] = _serialized(marker)
            if extra:
                data["an_attribute"] = _serialized(marker)
            m["data"] = json.dumps(data).encode()
            return m
        return change

    def replace(name: str, blob: bytes):
        def change(m):
            m[name] = blob
            return m
        return change

    def legacy(m):
        m.pop(RESUME_MEMBER, None)
        m.pop(RESUME_ARRAYS, None)
        m[LEGACY_MEMBER] = _pickle(marker)
        return m

    change = {"sb3_data": sb3_data(False), "sb3_data_unknown_key": sb3_data(True),
              "resume_json": replace(RESUME_MEMBER, _pickle(marker)),
              "resume_npz": replace(RESUME_ARRAYS, _object_npz(marker)),
              "legacy_resume_pkl": legacy,
              "policy_pth": replace("policy.pth", _pickle(marker)),
              "pytorch_variables": replace("pytorch_variables.pth", _pickle(marker)),
              "optimizer_pth": replace("policy.optimizer.pth", _pickle(marker))}.get(member)
    if change is not None:
        for path in ckpts:
            _rewrite_zip(path, change)
        return
    files = {"obs_norm": [p for p in (run / "checkpoints").glob("*.obs_norm.npz")],
             "replay_buffer_npz": [run / "checkpoints" / "replay_buffer.npz"]}
    if member in files:
        for path in files[member]:
            path.write_bytes(_object_npz(marker))
    elif member == "replay_buffer_pkl":
        (run / "checkpoints" / "replay_buffer.npz").unlink()
        (run / "checkpoints" / "replay_buffer.pkl").write_bytes(_pickle(marker))
    elif member == "config_json":
        (run / "config.json").write_bytes(_pickle(marker))
    else:
        raise AssertionError(member)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("runs")
    train.main(FLAGS + ["--out", str(root / "ppo")])
    train.main(SAC_FLAGS + ["--out", str(root / "sac")])
    return root


def _outcome(call) -> str:
    """'loaded' or 'refused' (exit status 2 with a one-line message); anything else fails."""
    try:
        call()
    except SystemExit as exc:
        assert exc.code == 2, exc.code
        return "refused"
    return "loaded"


PPO_MEMBERS = ["sb3_data", "sb3_data_unknown_key", "resume_json", "resume_npz", "legacy_resume_pkl",
               "policy_pth", "pytorch_variables", "optimizer_pth", "obs_norm", "config_json"]
SAC_MEMBERS = ["sb3_data", "replay_buffer_npz", "replay_buffer_pkl"]


FAST = {("ppo", "sb3_data"), ("ppo", "sb3_data_unknown_key"), ("ppo", "resume_npz"),
        ("ppo", "legacy_resume_pkl"), ("sac", "replay_buffer_pkl")}
CASES = [pytest.param(a, m, marks=() if (a, m) in FAST else pytest.mark.slow)
         for a, ms in (("ppo", PPO_MEMBERS), ("sac", SAC_MEMBERS)) for m in ms]


def test_the_payload_runs_when_unpickled(tmp_path):
    """The marker works: a plain ``pickle.loads`` of the payload creates it."""
    marker = tmp_path / "payload_ran"
    pickle.loads(_pickle(marker)).close()
    assert marker.exists()


@pytest.mark.parametrize("algo, member", CASES)
def test_a_tampered_run_runs_no_payload(runs, tmp_path, monkeypatch, capsys, algo, member):
    run = tmp_path / "run"
    shutil.copytree(runs / algo, run)
    marker = tmp_path / "payload_ran"
    tamper(run, member, marker)
    monkeypatch.setenv("MRENVS_ZOO", str(tmp_path / "zoo"))
    outcomes = {
        "resume": _outcome(lambda: train.main(["--resume", str(run)])),
        "export": _outcome(lambda: zoo.main(["export", str(run)])),
        "benchmark": _outcome(lambda: benchmark.main(["--tasks", TASK, "--policies", f"{algo}:{run}",
                                                      "--episodes", "1", "--out", str(tmp_path / "b"),
                                                      "--no-plots"])),
    }
    err = capsys.readouterr().err
    assert not marker.exists(), f"the payload in {member} ran ({outcomes})"
    for loader, outcome in outcomes.items():
        if outcome == "refused":
            assert "error:" in err, (loader, err[-500:])
    if member in ("sb3_data", "legacy_resume_pkl", "replay_buffer_pkl", "replay_buffer_npz"):
        # pickled entries rebuilt from the run's JSON, an older version's pickle ignored: all load
        assert outcomes == {"resume": "loaded", "export": "loaded", "benchmark": "loaded"}, outcomes
    if member in ("legacy_resume_pkl", "replay_buffer_pkl"):
        assert "--trust-pickles" in err
    if member == "sb3_data_unknown_key":
        assert "an_attribute" in err and set(outcomes.values()) == {"refused"}


def test_zoo_specs_stay_inside_the_zoo(tmp_path):
    (tmp_path / "zoo").mkdir()
    for spec in ["zoo:../x/ppo_shared/seed_0", "zoo:/etc/ppo/seed_0", "zoo:te/../../seed_0",
                 "zoo:te//seed_0", "zoo:te/ppo/..", "zoo:C:/x/seed_0"]:
        with pytest.raises(ValueError, match="zoo"):
            zoo.folder_of(spec, tmp_path / "zoo")
        with pytest.raises(ValueError, match="zoo"):
            zoo.expand(spec.rsplit("/", 1)[0], tmp_path / "zoo")
    # a run whose config names a task outside the zoo is not exported there (the export replaces it)
    with pytest.raises(ValueError, match="not a name inside the zoo"):
        zoo.seed_destination({"task": "../outside", "algo": "ppo", "mode": "shared", "seed": 0},
                             tmp_path / "zoo")

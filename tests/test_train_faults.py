"""train.py under faults: SIGKILL, SIGINT at an update boundary, a damaged or missing checkpoint.

Tiny runs (one env of six robots, 32-step rollouts = 192 rows, 16-unit nets) so the
whole file stays well under a minute and a half on the 2-core machine.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

from agents.policies.checkpoints import defect, read_state  # noqa: E402
from agents.training import train  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ROLLOUT = 32 * 6  # n_steps x rows (one env, six agents, shared mode)


def tiny(checkpoint_every: int = 10**6) -> list[str]:
    return ["--task", "target_enclosing", "--num-envs", "1", "--hp", "n_steps=32", "--hp", "batch_size=64",
            "--hp", "n_epochs=2", "--hp", 'policy_kwargs={"net_arch": [16, 16]}', "--env", "max_cycles=50",
            "--eval-every", "1000000", "--checkpoint-every", str(checkpoint_every), "--seed", "3"]


TINY = tiny()
SAC_TINY = ["--task", "target_enclosing", "--algo", "sac", "--mode", "team", "--num-envs", "1",
            "--hp", "learning_starts=40", "--hp", "buffer_size=1000", "--hp", "batch_size=32",
            "--hp", 'policy_kwargs={"net_arch": [16, 16]}', "--env", "max_cycles=50",
            "--eval-every", "1000000", "--checkpoint-every", "1000000", "--seed", "3", "--save-replay-buffer"]


def _params(path: Path, algo: str = "ppo") -> dict[str, torch.Tensor]:
    from stable_baselines3 import PPO, SAC

    model = {"ppo": PPO, "sac": SAC}[algo].load(path, device="cpu")
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


def _sigint_at(monkeypatch, step: int) -> None:
    """Send this process SIGINT once, from inside the rollout that crosses ``step``."""
    original = train.TrainingCallback._on_step
    sent = []

    def on_step(self):
        if self.model.num_timesteps >= step and not sent:
            sent.append(self.model.num_timesteps)
            os.kill(os.getpid(), signal.SIGINT)
        return original(self)

    monkeypatch.setattr(train.TrainingCallback, "_on_step", on_step)


@pytest.mark.parametrize("flags, total, stop_at, algo", [
    (TINY, 3 * ROLLOUT, ROLLOUT + 60, "ppo"),                       # episodes straddle the updates
    (TINY + ["--normalize-obs"], 3 * ROLLOUT, ROLLOUT + 60, "ppo"),  # + VecNormalize statistics
    (SAC_TINY, 120, 70, "sac"),                                       # + replay buffer
], ids=["ppo", "ppo-normalized", "sac"])
def test_interrupted_and_resumed_equals_uninterrupted(tmp_path, monkeypatch, capsys, flags, total,
                                                     stop_at, algo):
    torch.set_num_threads(1)
    straight, broken = tmp_path / "straight", tmp_path / "broken"
    train.main(flags + ["--timesteps", str(total), "--out", str(straight)])
    with monkeypatch.context() as m:
        _sigint_at(m, stop_at)
        train.main(flags + ["--timesteps", str(total), "--out", str(broken)])
    out = capsys.readouterr()
    assert "SIGINT: finishing the update in flight" in out.err and "SIGINT: saved" in out.out
    latest = broken / "checkpoints" / "latest.zip"
    state = read_state(latest)
    # stopped at the first update boundary after the signal, with counters that agree
    assert stop_at <= state["num_timesteps"] < total
    if algo == "ppo":
        assert state["num_timesteps"] % ROLLOUT == 0
        assert state["n_updates"] == 2 * state["num_timesteps"] // ROLLOUT  # n_epochs = 2 per update
    train.main(["--resume", str(broken)])
    assert f"from step {state['num_timesteps']}" in capsys.readouterr().out
    want, got = _params(straight / "checkpoints" / "latest.zip", algo), _params(latest, algo)
    assert want.keys() == got.keys()
    for key in want:
        assert torch.equal(want[key], got[key]), key


def test_sigkill_after_the_first_checkpoint_interval_resumes_and_finishes(tmp_path):
    run = tmp_path / "killed"
    total = 24 * ROLLOUT
    cmd = [sys.executable, "train.py", *TINY, "--timesteps", str(total), "--checkpoint-seconds", "0.5",
           "--out", str(run)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    latest = run / "checkpoints" / "latest.zip"
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline:  # a timed checkpoint after step 0
        if latest.exists() and read_state(latest)["num_timesteps"] > 0:
            break
        time.sleep(0.05)
    if proc.poll() is not None:
        _, err = proc.communicate()
        pytest.fail(f"the run ended (status {proc.returncode}) before it could be killed: {err[-2000:]}")
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    assert defect(latest) is None  # written atomically: intact even though the kill came mid-run
    saved = read_state(latest)["num_timesteps"]
    assert 0 < saved < total
    res = subprocess.run([sys.executable, "train.py", "--resume", str(run)], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert f"from step {saved}" in res.stdout
    assert read_state(latest)["num_timesteps"] >= total
    assert not list((run / "checkpoints").glob(".*"))  # no temporary file left behind


def test_damaged_newest_checkpoints_fall_back_to_the_newest_intact(tmp_path, capsys):
    run = tmp_path / "damaged"
    train.main(tiny(checkpoint_every=ROLLOUT) + ["--timesteps", str(2 * ROLLOUT), "--out", str(run)])
    ckpt = run / "checkpoints"
    steps = sorted(p.name for p in ckpt.glob("step_*.zip"))
    assert steps == [f"step_{ROLLOUT}.zip", f"step_{2 * ROLLOUT}.zip"]
    for name in ("latest.zip", f"step_{2 * ROLLOUT}.zip"):  # truncated, as a full disk would leave it
        data = (ckpt / name).read_bytes()
        (ckpt / name).write_bytes(data[: len(data) // 2])
    capsys.readouterr()
    train.main(["--resume", str(run), "--timesteps", str(3 * ROLLOUT)])
    out = capsys.readouterr()
    warnings = [line for line in out.err.splitlines() if "warning" in line]
    assert any("latest.zip" in w for w in warnings) and any(f"step_{2 * ROLLOUT}.zip" in w for w in warnings)
    assert any(f"resuming from {ckpt / f'step_{ROLLOUT}.zip'}" in w for w in warnings)
    assert f"from step {ROLLOUT}" in out.out
    assert read_state(ckpt / "latest.zip")["num_timesteps"] == 3 * ROLLOUT


@pytest.mark.parametrize("damage", ["none", "all"])
def test_resume_without_an_intact_checkpoint_refuses_in_one_line(tmp_path, capsys, damage):
    """No checkpoint at all (in this process), or only damaged ones (as a real process: exit
    status 2 and one line, no traceback)."""
    run = tmp_path / "early"
    train.main(TINY + ["--timesteps", str(ROLLOUT), "--out", str(run)])
    for p in (run / "checkpoints").iterdir():
        if damage == "none":
            p.unlink()
        else:
            p.write_bytes(b"PK\x03\x04 not a whole zip")
    capsys.readouterr()
    if damage == "none":
        with pytest.raises(SystemExit) as exit_:
            train.main(["--resume", str(run)])
        code, err = exit_.value.code, capsys.readouterr().err
    else:
        res = subprocess.run([sys.executable, "train.py", "--resume", str(run)], cwd=ROOT,
                             capture_output=True, text=True, timeout=120)
        code, err = res.returncode, res.stderr
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("train.py: error: --resume") and "checkpoint" in lines[0]
    if damage == "all":
        assert "latest.zip" in lines[0]


def test_checkpoint_of_an_older_train_py_resumes_with_a_warning(tmp_path, capsys):
    """A zip without the resume state (as train.py wrote before) still continues the run:
    fresh environments, the same step counter and parameters."""
    import zipfile

    from agents.policies.checkpoints import RESUME_MEMBER

    run = tmp_path / "old"
    train.main(TINY + ["--timesteps", str(ROLLOUT), "--out", str(run)])
    latest = run / "checkpoints" / "latest.zip"
    stripped = latest.with_name("stripped.zip")
    with zipfile.ZipFile(latest) as src, zipfile.ZipFile(stripped, "w") as dst:
        for item in src.infolist():
            if item.filename != RESUME_MEMBER:
                dst.writestr(item, src.read(item))
    for p in (run / "checkpoints").glob("*.zip"):
        if p != stripped:
            p.unlink()
    stripped.rename(latest)
    assert read_state(latest) is None
    before = _params(latest)
    capsys.readouterr()
    train.main(["--resume", str(run), "--timesteps", str(2 * ROLLOUT)])
    out = capsys.readouterr()
    assert "has no resume state" in out.err and f"from step {ROLLOUT}" in out.out
    assert read_state(latest)["num_timesteps"] == 2 * ROLLOUT
    assert any(not torch.equal(before[k], v) for k, v in _params(latest).items())  # it trained on


def _evaluations(run: Path) -> list[list[str]]:
    """eval.csv's rows without the wall-clock column: (timesteps, metrics...)."""
    import csv

    with open(run / "eval.csv", newline="") as f:
        return [row[:1] + row[2:] for row in csv.reader(f)]


def test_a_run_at_the_batch_defaults_resumed_from_a_checkpoint_evaluates_the_same(tmp_path, monkeypatch,
                                                                                 capsys):
    """train.py's batch defaults (hyperparams.toml's n_steps and batch_size, VecNormalize on
    observations and rewards, the default network) at a small env count: interrupted after the
    first update and resumed, the run's evaluations and final parameters equal an uninterrupted
    run's. 16 envs of six robots make a 6144-row rollout: one full 4096-row minibatch and a
    truncated one per epoch."""
    import tomllib

    torch.set_num_threads(1)
    defaults = tomllib.loads(train.HYPERPARAMS.read_text())["ppo"]
    rollout = defaults["n_steps"] * 16 * 6
    assert rollout > defaults["batch_size"]  # a full default minibatch in every epoch
    flags = ["--task", "target_enclosing", "--num-envs", "16", "--env", "max_cycles=100", "--seed", "5",
             "--eval-every", str(rollout), "--eval-episodes", "2", "--timesteps", str(3 * rollout),
             "--normalize-obs", "--normalize-reward"]  # the default (tuned off here)
    straight, broken = tmp_path / "straight", tmp_path / "broken"
    train.main(flags + ["--out", str(straight)])
    with monkeypatch.context() as m:
        _sigint_at(m, rollout + 100)
        train.main(flags + ["--out", str(broken)])
    assert "SIGINT: saved" in capsys.readouterr().out
    cfg = train.read_run_config(broken)
    assert {k: cfg["algo_kwargs"][k] for k in ("n_steps", "batch_size")} == \
        {k: defaults[k] for k in ("n_steps", "batch_size")}
    assert cfg["normalize_obs"] and cfg["normalize_reward"]
    latest = broken / "checkpoints" / "latest.zip"
    assert read_state(latest)["num_timesteps"] == 2 * rollout
    train.main(["--resume", str(broken)])
    out = capsys.readouterr().out
    assert f"from step {2 * rollout}" in out and "agent-steps/s end-to-end" in out
    want, got = _evaluations(straight), _evaluations(broken)
    assert [int(r[0]) for r in want[1:]] == [rollout, 2 * rollout, 3 * rollout]
    assert got == want
    ref, res = _params(straight / "checkpoints" / "latest.zip"), _params(latest)
    for key in ref:
        assert torch.equal(ref[key], res[key]), key

"""BenchMARL runs into the zoo and the benchmark (agents/training/marl.py, agents/policies/marl_policy.py).

Marked ``marl`` and skipped with a message without torchrl and BenchMARL (the ``marl`` extra). One
tiny MAPPO run (two 600-frame iterations on 40-step episodes, ~10 s) is trained once for the
module; on it:

* the run folder holds train.py's files in kind (config.json, eval.csv with train.py's columns,
  the best and the last actor), and ``agents.policies.zoo export`` puts it into a scratch zoo
  (``MRENVS_ZOO``) as ``mappo_shared`` with the record the results doc and the learning curves read;
* the zoo's policy acts with exactly the best actor's weights, and ``agents.evaluation.benchmark`` evaluates
  it beside the expert on two seeded episodes;
* the rebuilt plain-torch actor acts as BenchMARL's own actor does at evaluation
  (``ExplorationType.DETERMINISTIC``), to 1e-6, for MAPPO, IPPO, MASAC and the Normal head;
* bad flags end the command line with one line and exit status 2, before anything is written.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import mrenvs

pytestmark = pytest.mark.marl

try:
    import benchmarl  # noqa: F401
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from mrenvs.integrations import benchmarl as integration  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    pytest.skip(f"torchrl or benchmarl is not installed (pip install -e '.[marl]' && pip install --no-deps "
                f"benchmarl, see the README): {exc}", allow_module_level=True)

from agents.policies import zoo  # noqa: E402
from agents.policies.marl_policy import MarlObsNorm, actor_state_dict, policy_from_state  # noqa: E402
from agents.training import marl  # noqa: E402

TASK = "target_enclosing"
#: two 600-frame iterations of 6 envs x 100 steps, one pass of two minibatches each
TINY = ["--hp", "on_policy_collected_frames_per_batch=600", "--hp", "on_policy_n_envs_per_worker=6",
        "--hp", "on_policy_minibatch_size=300", "--hp", "on_policy_n_minibatch_iters=1",
        "--env", "max_cycles=40"]
TINY_OFF = ["--hp", "off_policy_collected_frames_per_batch=120", "--hp", "off_policy_n_envs_per_worker=6",
            "--hp", "off_policy_n_optimizer_steps=2", "--hp", "off_policy_train_batch_size=64",
            "--hp", "off_policy_memory_size=1000", "--env", "max_cycles=40"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One tiny MAPPO run (evaluated after each iteration) and its export into a scratch zoo."""
    torch.set_num_threads(1)
    base = tmp_path_factory.mktemp("marl")
    run = base / "runs" / "te_mappo_s3"
    marl.main(["train", "--task", TASK, "--algo", "mappo", "--seed", "3", "--frames", "1200",
               "--eval-every", "600", "--out", str(run), *TINY])
    root = base / "zoo"
    return run, root, zoo.export_run(run, root)


def test_the_run_folder_has_train_py_files(trained):
    run, _, _ = trained
    cfg = json.loads((run / "config.json").read_text())
    assert (cfg["algo"], cfg["mode"], cfg["backend"], cfg["seed"]) == ("mappo", "shared", "benchmarl", 3)
    assert cfg["env"] == {**mrenvs.task_entry(TASK).benchmark_config, "max_cycles": 40}
    assert cfg["experiment"]["on_policy_collected_frames_per_batch"] == 600
    assert cfg["experiment"]["lr"] == marl.ON_POLICY_SETTINGS["lr"] and cfg["model"]["num_cells"] == [64, 64]
    assert cfg["command"].startswith("python -m agents.training.marl train --task target_enclosing")
    with open(run / "eval.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["timesteps", "unix_time", *mrenvs.task_entry(TASK).main_metrics]
    # evaluated after each 600-frame iteration; steps are agent-steps (6 robots)
    assert [int(r[0]) for r in rows[1:]] == [600 * 6, 1200 * 6]
    assert all(np.isfinite(float(v)) for r in rows[1:] for v in r[2:])
    end = json.loads((run / "checkpoints" / "latest.json").read_text())
    assert (end["frames"], end["timesteps"], end["stopped_by"]) == (1200, 7200, "frames")
    assert 0 < end["wall_s"] < 300
    best = json.loads((run / "checkpoints" / "best.json").read_text())
    assert best["timesteps"] in (3600, 7200)
    # the best is the better of the two evaluations, compared in the main metrics' order
    values = [[float(v) for v in r[2:]] for r in rows[1:]]
    assert best["values"] == min(values)


def test_export_into_the_zoo(trained):
    run, root, dest = trained
    assert dest == root / TASK / "mappo_shared" / "seed_3"
    assert {p.name for p in dest.iterdir()} == {"policy.pt", "policy.obs_norm.npz", "config.json", "eval.csv"}
    state = torch.load(dest / "policy.pt", map_location="cpu", weights_only=True)
    assert all(isinstance(v, torch.Tensor) for v in state.values())
    assert sorted(state) == ["0.bias", "0.weight", "2.bias", "2.weight", "4.bias", "4.weight"]
    record = zoo.read_config(dest)["zoo"]
    best = json.loads((run / "checkpoints" / "best.json").read_text())
    assert record["checkpoint_step"] == best["timesteps"] and record["trained_timesteps"] == 7200
    assert record["trained_frames"] == 1200 and record["wall_s"] > 0
    (start, stop), = record["segments"]
    assert stop - start == pytest.approx(record["wall_s"], abs=0.2)
    assert zoo.expand(f"zoo:{TASK}/mappo_shared", root) == [f"zoo:{TASK}/mappo_shared/seed_3"]
    (run / "checkpoints" / "latest.json").rename(run / "latest.json.bak")  # as if still training
    try:
        with pytest.raises(FileNotFoundError, match="has not finished"):
            zoo.export_run(run, root)
    finally:
        (run / "latest.json.bak").rename(run / "checkpoints" / "latest.json")


def test_zoo_policy_acts_with_the_best_actor_and_the_benchmark_runs_it(trained, tmp_path, monkeypatch):
    run, root, _ = trained
    from agents.evaluation.benchmark import main as benchmark_main
    from agents.reporting.tables import read_rows
    from mrenvs.core.sim import BatchedSim
    from mrenvs.faces.parallel import public_info

    monkeypatch.setenv("MRENVS_ZOO", str(root))
    task_cls = mrenvs.task_module(TASK).Task
    sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(max_cycles=40), num_envs=3)
    public = public_info(sim.task)
    spec = f"zoo:{TASK}/mappo_shared/seed_3"
    loaded = zoo.load_zoo_policy(spec, public, 3)
    cfg = json.loads((run / "config.json").read_text())
    saved = MarlObsNorm.load(run / "checkpoints" / "best.pt")
    best = policy_from_state(torch.load(run / "checkpoints" / "best.pt", weights_only=True), cfg, public, 3,
                             obs_norm=saved)
    # the zoo entry carries the statistics the best actor was trained behind, value for value
    assert cfg["normalization"]["observations"] and loaded.obs_norm is not None
    np.testing.assert_array_equal(loaded.obs_norm.loc, saved.loc)
    np.testing.assert_array_equal(loaded.obs_norm.scale, saved.scale)
    assert loaded.obs_norm.loc.shape == (6, public.obs_dim) and not np.allclose(saved.scale, 1.0)
    obs = sim.reset(seed=[0, 1, 2])
    for _ in range(5):
        a = loaded.act(obs)
        np.testing.assert_array_equal(a, best.act(obs))
        assert a.shape == (3, 6, 2) and np.all(np.abs(a) < 1)
        obs, *_ = sim.step(a)

    out = tmp_path / "bench"
    benchmark_main(["--tasks", TASK, "--policies", f"expert,zoo:{TASK}/mappo_shared", "--episodes", "2",
                    "--no-plots", "--out", str(out)])
    rows = read_rows(out / "benchmark.csv")
    assert {r["policy"] for r in rows} == {"expert", spec}
    assert all(r["episodes"] == 2 for r in rows)
    mine = {r["metric"]: r for r in rows if r["policy"] == spec}
    assert set(mine) == set(mrenvs.task_entry(TASK).main_metrics)
    assert all(np.isfinite(r["mean"]) for r in mine.values())


def test_the_results_doc_and_learning_curves_read_the_record(trained, monkeypatch):
    run, root, _ = trained
    from agents.reporting.lineup import METHOD_LABELS, zoo_policies
    from agents.reporting.results_doc import zoo_training_lines
    from agents.reporting.robust_plots import learning_curves

    monkeypatch.setenv("MRENVS_ZOO", str(root))
    assert f"zoo:{TASK}/mappo_shared" in zoo_policies(TASK)
    lines = zoo_training_lines(TASK)
    row = next(line for line in lines if "mappo_shared" in line and line.startswith("|"))
    assert METHOD_LABELS["mappo_shared"] == "MAPPO (BenchMARL)" in row
    assert "7,200 (1,200 frames)" in row
    assert any(line.startswith(f"- `zoo:{TASK}/mappo_shared` (seed 3): `python -m agents.training.marl train")
               for line in lines)
    curves = learning_curves(TASK, [f"zoo:{TASK}/mappo_shared"], "radius_error_max")
    curve = curves[f"zoo:{TASK}/mappo_shared"]
    assert list(curve["steps"]) == [3600, 7200] and curve["values"].shape == (1, 2)
    assert np.all(curve["wall"] > 0)


def _tiny_experiment(tmp_path: Path, algo: str, extra: list[str] = ()):
    """A BenchMARL experiment as agents.training.marl configures it, trained one tiny iteration."""
    from benchmarl.experiment import Experiment

    args = marl.make_parser().parse_args(["train", "--task", TASK, "--algo", algo, "--out", str(tmp_path),
                                          *(TINY if algo in marl.ON_POLICY else TINY_OFF), *extra])
    args.frames = 1
    cfg, task, algorithm, model, experiment = marl.build_configs(args)
    experiment.save_folder = str(tmp_path)
    exp = Experiment(task=task, algorithm_config=algorithm, model_config=model, critic_model_config=model,
                     seed=0, config=experiment)
    exp.run()  # one iteration: the actor's weights are trained ones, not the initialisation
    return cfg, exp


@pytest.mark.parametrize(("algo", "extra"), [("mappo", []), ("ippo", []), ("masac", []),
                                             ("mappo", ["--hp", "use_tanh_normal=false"])],
                         ids=["mappo", "ippo", "masac", "mappo-normal"])
def test_the_rebuilt_actor_acts_as_benchmarls_deterministic_actor(algo, extra, tmp_path):
    torch.set_num_threads(1)
    cfg, exp = _tiny_experiment(tmp_path, algo, extra)
    env = exp.test_env
    actor = exp.algorithm.get_policy_for_loss("agents")
    from mrenvs.faces.parallel import public_info

    base = env.base_env
    rebuilt = policy_from_state(actor_state_dict(exp), cfg, public_info(base.sim.task), base.num_envs)
    td = env.reset()
    for _ in range(20):
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            td = actor(td)
        theirs = td["agents", "action"].numpy()
        mine = rebuilt.act(td["agents", "observation"].numpy())
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-6)
        assert np.abs(mine).max() > 1e-3  # acting, not a zero output
        td = env.step(td)["next"]
    if cfg["algo_kwargs"]["use_tanh_normal"]:
        assert np.all(np.abs(mine) < 1)


@pytest.mark.parametrize("algo", ["mappo", "masac"])
def test_the_rebuilt_actor_behind_the_saved_statistics_acts_on_raw_observations_as_benchmarls(algo, tmp_path):
    """Behind its normaliser, BenchMARL's actor sees ``(observation - loc) / scale``; the rebuilt
    actor given the raw observations and those statistics, saved to and read back from disk as the
    zoo keeps them, acts the same (to 1e-6, the rebuilt actor's tolerance), step after step while
    the statistics move."""
    from mrenvs.faces.parallel import public_info
    from mrenvs.integrations.torchrl import observation_norm

    torch.set_num_threads(1)
    cfg, exp = _tiny_experiment(tmp_path, algo)
    assert cfg["normalization"]["observations"] and cfg["normalization"]["reward_scale"] > 0
    env, actor = exp.test_env, exp.algorithm.get_policy_for_loss("agents")
    base = env.base_env
    public = public_info(base.sim.task)
    state = actor_state_dict(exp)
    td = env.reset()
    for step in range(15):
        raw = base.sim.observe()  # what the env delivered before the transform
        loc, scale = observation_norm(env).loc_scale()[("agents", "observation")]
        MarlObsNorm(loc, scale).save(tmp_path / "policy.pt")
        stats = MarlObsNorm.load(tmp_path / "policy.pt")
        seen = td["agents", "observation"].numpy()
        np.testing.assert_array_equal(stats(torch.as_tensor(raw)).numpy(), seen)
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            td = actor(td)
        mine = policy_from_state(state, cfg, public, base.num_envs, obs_norm=stats).act(raw)
        np.testing.assert_allclose(mine, td["agents", "action"].numpy(), rtol=0, atol=1e-6)
        if step == 0:  # without the statistics the actor acts otherwise
            plain = policy_from_state(state, cfg, public, base.num_envs).act(raw)
            assert np.abs(plain - mine).max() > 1e-3
        td = env.step(td)["next"]


def test_bad_flags_end_with_one_line_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "run"
    cases = [(["--hp", "nope=1"], "--hp nope: not a setting"),
             (["--hp", "evaluation=true"], "--hp evaluation: not a setting"),
             (["--hp", "lr=fast"], "--hp lr=\"fast\": must be a number"),
             (["--hp", "use_tanh_normal=1"], "must be true or false"),
             (["--env", "no_such_key=1"], "--env"),
             (["--minutes", "0"], "--minutes must be > 0"),
             (["--frames", "0"], "--frames"),
             (["--algo", "qmix"], "--algo")]
    for flags, message in cases:
        argv = ["train", "--task", TASK, "--algo", "mappo", "--out", str(out), *flags]
        with pytest.raises(SystemExit) as exc:
            marl.main(argv)
        assert exc.value.code == 2, flags
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, (flags, err)
        assert not out.exists(), flags
    out.mkdir()
    (out / "config.json").write_text("{}")
    with pytest.raises(SystemExit):
        marl.main(["train", "--task", TASK, "--algo", "mappo", "--out", str(out)])
    assert "holds a run already" in capsys.readouterr().err


def test_the_wall_clock_budget_stops_a_run_with_a_closing_evaluation(tmp_path):
    """Without --frames the run ends by its --minutes (here 3 s): between iterations, with one
    more evaluation of the last actor, and still exports."""
    torch.set_num_threads(1)
    run = tmp_path / "run"
    marl.main(["train", "--task", TASK, "--algo", "mappo", "--minutes", "0.05", "--eval-every", "100000",
               "--out", str(run), *TINY])
    end = json.loads((run / "checkpoints" / "latest.json").read_text())
    assert end["stopped_by"] == "minutes" and end["frames"] % 600 == 0 and end["frames"] >= 600
    with open(run / "eval.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["timesteps"]) for r in rows] == [end["timesteps"]]  # the closing evaluation only
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["frames"] is None and cfg["timesteps"] is None and cfg["minutes"] == 0.05
    dest = zoo.export_run(run, tmp_path / "zoo")
    assert zoo.read_config(dest)["zoo"]["stopped_by"] == "minutes"


def test_a_diverged_update_stops_the_run(tmp_path):
    """A learning rate of 1e30 makes the actor's weights NaN within the first iteration: the run
    stops at that iteration's end (not collecting with NaN actions until its budget), says so in
    latest.json, and the export names why there is no actor to export."""
    torch.set_num_threads(1)
    run = tmp_path / "run"
    marl.main(["train", "--task", TASK, "--algo", "mappo", "--frames", "2400", "--eval-every", "600",
               "--out", str(run), "--hp", "lr=1e30", *TINY])
    end = json.loads((run / "checkpoints" / "latest.json").read_text())
    assert (end["stopped_by"], end["diverged_at_frames"], end["frames"]) == ("diverged", 600, 600)
    assert not marl.actor_is_finite(torch.load(run / "checkpoints" / "latest.pt"))
    assert not (run / "checkpoints" / "best.pt").exists()  # its evaluation was never reached
    with pytest.raises(FileNotFoundError, match="diverged at 600 frames, before its first evaluation"):
        zoo.export_run(run, tmp_path / "zoo")


def test_a_run_without_a_finite_evaluation_exports_its_last_actor(trained, tmp_path):
    """Where every evaluation failed (no finite main metric, so no best.pt), the export keeps the
    last actor, as train.py's runs fall back to latest.zip: the seed stays in its row."""
    import shutil

    run = tmp_path / trained[0].name
    shutil.copytree(trained[0], run)
    for name in ("best.pt", "best.json"):
        (run / "checkpoints" / name).unlink()
    dest = zoo.export_run(run, tmp_path / "zoo")
    rec = zoo.read_config(dest)["zoo"]
    end = json.loads((run / "checkpoints" / "latest.json").read_text())
    assert (rec["checkpoint"], rec["best_on_eval_seeds"]) == ("latest.pt", None)
    assert (rec["checkpoint_step"], rec["checkpoint_frames"]) == (end["timesteps"], end["frames"])
    assert (dest / "policy.pt").read_bytes() == (run / "checkpoints" / "latest.pt").read_bytes()


def test_every_train_flag_has_help_with_its_default():
    parser = marl.make_parser()
    train = parser._subparsers._group_actions[0].choices["train"]
    formatter = train._get_formatter()
    for action in train._actions:
        if action.dest == "help":
            continue
        text = formatter._get_help_string(action)
        assert action.help and ("default" in text or "required" in text), (action.option_strings, text)


def test_a_matched_campaign_job_trains_its_agent_steps_and_exports_under_its_label(tmp_path, monkeypatch):
    """The matched plan's MARL job: ``--agent-steps`` sets the frames (agent-steps over the
    task's six robots), and the export carries the budget's label and the CPU-seconds."""
    from agents.training import campaign

    torch.set_num_threads(1)
    root = tmp_path / "zoo"
    monkeypatch.setenv("MRENVS_ZOO", str(root))
    job = campaign.Job(TASK, "mappo", "shared", 0, 7200, ("--eval-every", "600", *TINY), extend=False,
                       label=campaign.budget_label(7200))
    monkeypatch.setitem(campaign.PLANS, "matched", lambda tasks, seeds, budget: [job])
    campaign.main(["matched", "--tasks", TASK, "--seeds", "0", "--jobs", "1", "--budget", "7200",
                   "--out", str(tmp_path / "runs")])
    state = json.loads((tmp_path / "runs" / "matched.json").read_text())[job.name]
    assert state["status"] == "exported", state
    record = json.loads((root / TASK / "mappo_shared_7200" / "seed_0" / "config.json").read_text())
    assert record["timesteps"] == 7200 and record["zoo"]["trained_timesteps"] == 7200
    assert record["zoo"]["cpu_s"] == state["cpu_s"] > 0

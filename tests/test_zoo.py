"""The zoo of trained policies (agents/policies/zoo.py) and the robust statistics
(agents/reporting/statistics.py).

The reproduction check re-evaluates a committed zoo policy on two of the benchmark's seeded
episodes and compares with the per-episode values docs/results/<task>/episodes.csv holds for
it: counts, flags and missing values exactly, float values to a relative ``1e-9``. The policy,
the simulator and the episode seeds fix them, but not their last bits: NumPy's and torch's
kernels are dispatched by CPU feature (AVX-512, AVX2/FMA3), and a 1-ulp difference in a
step carries through a 3000-step episode. Measured on an AVX-512 machine against the
committed values (written on another CPU): ``radius_error_max`` differs in the 14th digit
(``< 1e-13`` relative); over the whole episodes.csv of target_enclosing, 53 of 120 rows
differ, all by ``<= 3e-13`` relative. ``1e-9`` is four orders of magnitude above that and far
below any difference the tables print (4 significant digits).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

import mrenvs  # noqa: E402
from agents.evaluation.benchmark import evaluate, metric_values, read_episodes  # noqa: E402
from agents.policies import zoo  # noqa: E402
from agents.reporting import statistics as st  # noqa: E402
from agents.reporting.lineup import METHOD_NAME  # noqa: E402

ROOT = zoo.ROOT
REPRO_TASK, REPRO_METHOD = "target_enclosing", "ppo_shared"
#: relative tolerance of re-evaluated float metrics (module docs: why)
REPRO_RTOL = 1e-9


def test_zoo_policy_reproduces_the_committed_per_episode_values():
    torch.set_num_threads(1)  # as the benchmark runs learned policies
    spec = f"zoo:{REPRO_TASK}/{REPRO_METHOD}/seed_0"
    rows = [r for r in read_episodes(ROOT / "docs" / "results" / REPRO_TASK / "episodes.csv")
            if r["policy"] == spec]
    assert rows, f"docs/results/{REPRO_TASK}/episodes.csv has no rows of {spec}"
    wanted = {r["episode_seed"]: r for r in rows}
    res = evaluate(REPRO_TASK, spec, [0, 1])
    for key in mrenvs.task_entry(REPRO_TASK).main_metrics:
        got = list(metric_values(res, key))
        want = [wanted[0][key], wanted[1][key]]
        for g, w in zip(got, want, strict=True):
            if isinstance(w, float) and isinstance(g, float) and np.isfinite(w):
                assert g == pytest.approx(w, rel=REPRO_RTOL, abs=0.0), key
            else:  # counts, flags, missing values: exactly
                assert (g == w) or (g != g and w != w), key


def test_committed_zoo_layout_and_size():
    """Every seed folder holds the actor's weights (no critic, no optimizer state), its
    training config and eval curve; the zoo stays under 50 MB."""
    folders = [f for t in mrenvs.TASKS for m in zoo.methods(t) for f in zoo.seed_folders(t, m)]
    assert folders, "the zoo is empty"
    for folder in folders:
        assert {"policy.pt", "config.json", "eval.csv"} <= {p.name for p in folder.iterdir()}, folder
        state = torch.load(folder / "policy.pt", map_location="cpu", weights_only=True)
        assert all(isinstance(v, torch.Tensor) for v in state.values())
        assert not any("optim" in k for k in state), folder
        assert not any(k.startswith(zoo.CRITIC_PREFIXES) for k in state), folder
        cfg = zoo.read_config(folder)
        # a run's last checkpoint (zoo export --final) sits under <algo>_<mode>_final, a run of the
        # matched-budget plan under <algo>_<mode>_<budget>[_final], trained for that budget
        final = ("_final" if cfg["zoo"]["checkpoint"] == "latest.zip"
                 and folder.parent.name.endswith("_final") else "")
        parts = METHOD_NAME.fullmatch(folder.parent.name)
        budget = f"_{parts['budget']}" if parts["budget"] else ""
        assert folder.name == f"seed_{cfg['seed']}"
        assert folder.parent.name == zoo.method_name(cfg) + budget + final, folder
        if budget:
            steps = float(parts["budget"].replace("M", "e6").replace("k", "e3"))
            trained = cfg["zoo"]["trained_timesteps"]
            assert steps <= trained < 1.1 * steps, (folder, trained)  # rounded up to whole rollouts
        assert cfg["zoo"]["wall_s"] > 0 and cfg["zoo"]["checkpoint_step"] > 0
    assert zoo.size_bytes() < 50e6


def test_export_and_load_act_like_the_checkpoint(tmp_path):
    """A tiny run exported into a scratch zoo acts exactly like its SB3 checkpoint, and
    ``zoo:TASK/METHOD`` expands to its seeds."""
    from agents.training.train import main as train_main

    torch.set_num_threads(1)
    runs = []
    for seed in (0, 1):
        run = tmp_path / "runs" / f"te_s{seed}"
        train_main(["--task", "target_enclosing", "--timesteps", "512", "--num-envs", "2",
                    "--seed", str(seed),
                    "--hp", "n_steps=32", "--hp", "batch_size=64", "--env", "max_cycles=40",
                    "--eval-every", "384", "--eval-episodes", "1", "--checkpoint-every", "384",
                    "--out", str(run)])
        runs.append(run)
    root = tmp_path / "zoo"
    for run in runs:
        dest = zoo.export_run(run, root)
        assert dest == root / "target_enclosing" / "ppo_shared" / dest.name
        saved = torch.load(dest / "policy.pt", map_location="cpu", weights_only=True)
        assert saved and not any(k.startswith(zoo.CRITIC_PREFIXES) for k in saved)  # the actor only
        # the record is the command a user retypes, with no folder of this machine in it
        command = zoo.read_config(dest)["command"]
        assert command.startswith("python train.py --task target_enclosing ")
        assert str(tmp_path) not in command and command.endswith(f"--out runs/{run.name}")
    assert zoo.expand("zoo:target_enclosing/ppo_shared", root) == [
        "zoo:target_enclosing/ppo_shared/seed_0", "zoo:target_enclosing/ppo_shared/seed_1"]
    with pytest.raises(ValueError, match="no seeds of target_enclosing/sac_shared"):
        zoo.expand("zoo:target_enclosing/sac_shared", root)

    from mrenvs.core.sim import BatchedSim
    from mrenvs.faces.parallel import public_info

    task_cls = mrenvs.task_module("target_enclosing").Task
    sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(max_cycles=40), num_envs=3)
    public = public_info(sim.task)
    from agents.policies.sb3_policy import load_batch_policy

    from_zoo = zoo.load_zoo_policy("zoo:target_enclosing/ppo_shared/seed_1", public, 3, root)
    from_run = load_batch_policy(f"ppo:{runs[1]}", public, 3)
    obs = sim.reset(seed=[0, 1, 2])
    for _ in range(10):
        a, b = from_zoo.act(obs), from_run.act(obs)
        np.testing.assert_array_equal(a, b)
        obs, *_ = sim.step(a)


def test_weights_that_lack_an_actor_parameter_or_hold_a_foreign_key_are_refused(tmp_path):
    """The value function's weights may be absent from an entry (acting never reads them); an
    actor parameter may not, and a key the policy does not have is not silently dropped."""
    folder = zoo.folder_of(f"zoo:{REPRO_TASK}/{REPRO_METHOD}/seed_0")
    cfg = zoo.read_config(folder)
    state = torch.load(folder / "policy.pt", map_location="cpu", weights_only=True)
    zoo.build_policy(cfg, state)  # the committed (actor-only) weights load
    actor_key = next(k for k in state if k.startswith("action_net."))
    with pytest.raises(ValueError, match=f"missing \\['{actor_key}'\\]"):
        zoo.build_policy(cfg, {k: v for k, v in state.items() if k != actor_key})
    with pytest.raises(ValueError, match="unexpected \\['extra.weight'\\]"):
        zoo.build_policy(cfg, {**state, "extra.weight": torch.zeros(1)})


def test_slim_drops_the_critic_and_keeps_what_the_policy_does(tmp_path):
    """``zoo slim`` rewrites an entry that still holds its value function to the actor's
    weights, tensor for tensor, and the rebuilt policy acts as before."""
    source = zoo.folder_of(f"zoo:{REPRO_TASK}/{REPRO_METHOD}/seed_0")
    cfg = zoo.read_config(source)
    full = zoo.build_policy(cfg, torch.load(source / "policy.pt", map_location="cpu", weights_only=True))
    entry = tmp_path / "zoo" / REPRO_TASK / REPRO_METHOD / "seed_0"
    shutil.copytree(source, entry)
    torch.save(full.state_dict(), entry / "policy.pt")  # with the (freshly built) critic
    assert zoo.slim(tmp_path / "zoo") == 1 and zoo.slim(tmp_path / "zoo") == 0
    kept = torch.load(entry / "policy.pt", map_location="cpu", weights_only=True)
    assert kept.keys() == zoo.actor_state(full.state_dict()).keys()
    obs = np.random.default_rng(0).normal(size=(16,) + full.observation_space.shape).astype(np.float32)
    np.testing.assert_array_equal(zoo.build_policy(cfg, kept).predict(obs, deterministic=True)[0],
                                  full.predict(obs, deterministic=True)[0])


def test_portable_command_drops_the_training_machines_folders():
    """An absolute program path and absolute run paths become the checkout-relative form;
    a relative command and its other words are left as they are."""
    cmd = ("/srv/x/train.py --task dislodging --env start=random --out /srv/x/runs/c/dl_s0 "
           "--resume /srv/x/runs/c/dl_s0")
    assert zoo.portable_command(cmd) == ("python train.py --task dislodging --env start=random "
                                         "--out runs/dl_s0 --resume runs/dl_s0")
    same = "train.py --task leader_following --out runs/lf_s0"
    assert zoo.portable_command(same) == same
    # an older record names a program by the module it had then: the command names today's
    old = "python -m agents.marl train --task dislodging --algo mappo --seed 0 --out /srv/x/runs/m"
    assert zoo.portable_command(old) == ("python -m agents.training.marl train --task dislodging "
                                         "--algo mappo --seed 0 --out runs/m")


def test_every_command_the_results_pages_give_names_a_program_that_exists():
    """The training commands on docs/results/<task>.md run in a checkout: each ``python -m``
    module is importable and each script is there."""
    import importlib.util
    import re

    commands = [c for page in (ROOT / "docs" / "results").glob("*.md")
                for c in re.findall(r"`((?:python|train\.py)[^`]*)`", page.read_text())]
    assert commands
    for command in commands:
        words = command.split()
        if words[:2] == ["python", "-m"]:
            assert importlib.util.find_spec(words[2]) is not None, command
        elif words[0] == "python":
            assert (ROOT / words[1]).exists(), command


@pytest.mark.parametrize("task", [t for t in mrenvs.TASKS
                                  if (ROOT / "docs" / "results" / t / "aggregate.csv").exists()])
def test_committed_aggregates_follow_from_the_committed_episodes(task):
    """docs/results/<task>/aggregate.csv (and matched.csv, the rows at a matched budget, each
    budget its own comparison) is exactly what agents.reporting.statistics makes of the
    committed per-episode values (seeded bootstrap), so the zoo regeneration, which
    reproduces the episodes, reproduces the tables."""
    pytest.importorskip("rliable")
    import csv

    rows = read_episodes(ROOT / "docs" / "results" / task / "episodes.csv")
    metrics = mrenvs.task_entry(task).main_metrics
    scores: dict[str, dict[str, list[list[float]]]] = {}
    ended: dict[str, list[list[bool]]] = {}
    for policy in dict.fromkeys(r["policy"] for r in rows):
        mine = [r for r in rows if r["policy"] == policy]
        per = scores.setdefault(mine[0]["method"], {})
        for k in metrics:
            per.setdefault(k, []).append([np.nan if r[k] is None else r[k] for r in mine])
        ended.setdefault(mine[0]["method"], []).append([r["ended_early"] for r in mine])
    raw = {m: {k: np.array(v) for k, v in per.items()} for m, per in scores.items()}
    early = {m: np.array(v) for m, v in ended.items()}
    folder = ROOT / "docs" / "results" / task
    for budget, scores in st.failure_scored_by_comparison(task, raw, early).items():
        got = st.aggregate_rows(task, scores, {m: early[m] for m in scores})
        name = "aggregate.csv" if budget == "" else "matched.csv"
        with open(folder / name, newline="") as f:
            committed = [r for r in csv.DictReader(f) if r.pop("budget", "") == budget]
        assert len(got) == len(committed), (budget, name)
        for mine, theirs in zip(got, committed):
            assert {k: str(v) for k, v in mine.items()} == theirs


def _csv_rows(path) -> list[dict[str, str]]:
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


#: relative tolerance of a whole regenerated table: its learned policies act through float32
#: networks and its long episodes carry a last-bit difference through thousands of steps
#: (measured under the tables' kernels, :data:`TABLE_KERNELS`: none; on another machine the
#: summation order of a BLAS call can still move a value by a few ulps). Far below the 4
#: significant digits the tables print.
REGEN_RTOL = 1e-6
#: the NumPy kernels the committed tables are written with (benchmarks/results.sh): NumPy's
#: AVX-512 transcendental kernels round differently from its AVX2 and SSE ones, and the
#: event-triggered and failure-terminated tasks amplify that. Measured on an AVX-512 machine
#: with them enabled: dislodging's per-episode values moved by up to 4e-2 relative (even the
#: expert's, 7e-3: an event fires a step earlier), manipulator_consensus MAPPO's by 1e-2;
#: with them disabled, the regenerated tables equal the committed ones.
TABLE_KERNELS = {"NPY_DISABLE_CPU_FEATURES": "AVX512_ICL AVX512_SPR X86_V4"}


def _same_value(got: str, want: str) -> bool:
    if got == want:
        return True
    try:
        g, w = float(got), float(want)
    except ValueError:
        return False
    return bool(np.isfinite(w)) and g == pytest.approx(w, rel=REGEN_RTOL, abs=0.0)


def _same_cell(got: str, want: str) -> bool:
    """Equal text, or floats (one, or a ``;``-separated list) within :data:`REGEN_RTOL`."""
    g, w = got.split(";"), want.split(";")
    return len(g) == len(w) and all(_same_value(a, b) for a, b in zip(g, w, strict=True))


@pytest.mark.slow
def test_from_zoo_regeneration_reproduces_the_committed_tables(tmp_path, monkeypatch):
    """``python -m agents.evaluation.benchmark --from-zoo --jobs 2`` (minutes per task, two tasks at a time,
    each in its own spawned process, under :data:`TABLE_KERNELS`) writes the committed
    per-episode values and aggregate tables of every zoo task: the same rows and columns, text
    and counts exactly, floats to :data:`REGEN_RTOL` (benchmark.csv also holds the evaluation's
    wall seconds, which vary). Every task is compared before the test fails."""
    from agents.evaluation.benchmark import main
    from agents.reporting.lineup import zoo_tasks

    for key, value in TABLE_KERNELS.items():
        monkeypatch.setenv(key, value)  # read by NumPy in each spawned task process
    tasks = zoo_tasks()
    assert tasks
    main(["--from-zoo", "--no-plots", "--jobs", "2", "--out", str(tmp_path)])
    differences = []
    for task in tasks:
        names = ["episodes.csv", "aggregate.csv"]
        names += ["matched.csv"] if (ROOT / "docs" / "results" / task / "matched.csv").exists() else []
        for name in names:
            got = _csv_rows(tmp_path / task / name)
            want = _csv_rows(ROOT / "docs" / "results" / task / name)
            if len(got) != len(want):
                differences.append((task, name, "rows", len(got), len(want)))
                continue
            for i, (g, w) in enumerate(zip(got, want, strict=True)):
                if g.keys() != w.keys():
                    differences.append((task, name, "columns", list(g), list(w)))
                    break
                bad = {k: (g[k], w[k]) for k in w if not _same_cell(g[k], w[k])}
                if bad:
                    differences.append((task, name, i, w.get("policy", w.get("method")), bad))
    assert not differences, differences


def test_a_learned_policy_runs_at_the_control_period_it_was_trained_at():
    """delayed_sync's shared PPO trained at 10 ms (action_repeat 10); the benchmark steps its
    episodes at 10 ms, the expert's at the benchmark's 1 ms, from the same seeded starts."""
    from agents.policies.zoo import trained_action_repeat

    spec = "zoo:delayed_sync/ppo_shared/seed_0"
    if not (zoo.zoo_root() / "delayed_sync" / "ppo_shared" / "seed_0").is_dir():
        pytest.skip("no delayed_sync shared PPO in the zoo")
    assert trained_action_repeat(spec) == 10
    assert trained_action_repeat("zoo:target_enclosing/ppo_shared/seed_0") is None
    assert trained_action_repeat("expert") is None
    config = {**mrenvs.task_entry("delayed_sync").benchmark_config, "max_cycles": 5}
    learned = evaluate("delayed_sync", spec, [0], config=config)
    expert = evaluate("delayed_sync", "expert", [0], config=config)
    assert learned.times[1] == pytest.approx(10 * expert.times[1])


def test_a_normalised_policy_saved_to_the_zoo_and_reloaded_acts_identically(tmp_path, monkeypatch):
    """A run behind VecNormalize (train.py's default where the task's tuned section does not turn
    it off) exports its observation statistics with its
    weights; the zoo policy holds them value for value and acts as the checkpoint acts on
    VecNormalize's normalised observations, and the benchmark, the stress suite and the viewer
    load it with them (all through agents.policies.specs.make_batch_policy)."""
    from stable_baselines3 import PPO

    from agents.evaluation import stress
    from agents.policies.sb3_policy import ObsNormalizer, read_run
    from agents.policies.specs import make_batch_policy
    from agents.training.train import main as train_main
    from mrenvs.apps.play import Viewer
    from mrenvs.core.sim import BatchedSim
    from mrenvs.faces.parallel import public_info

    torch.set_num_threads(1)
    run = tmp_path / "runs" / "te_s2"
    train_main(["--task", "target_enclosing", "--timesteps", "512", "--num-envs", "2", "--seed", "2",
                "--hp", "n_steps=32", "--hp", "batch_size=64", "--env", "max_cycles=40",
                "--eval-every", "384", "--eval-episodes", "1", "--checkpoint-every", "384",
                "--normalize-obs", "--normalize-reward", "--out", str(run)])
    root = tmp_path / "zoo"
    dest = zoo.export_run(run, root)
    assert (dest / "policy.obs_norm.npz").is_file() and zoo.read_config(dest)["normalize_obs"]
    _, ckpt = read_run(run)
    saved = ObsNormalizer.load(ckpt)
    assert saved is not None and not np.allclose(saved.mean, 0) and not np.allclose(saved.var, 1)
    monkeypatch.setenv("MRENVS_ZOO", str(root))
    spec = "zoo:target_enclosing/ppo_shared/seed_2"
    task_cls = mrenvs.task_module("target_enclosing").Task
    sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(max_cycles=40), num_envs=3)
    public = public_info(sim.task)
    loaded = make_batch_policy(spec, public, 3, seed=0)
    np.testing.assert_array_equal(loaded.obs_norm.mean, saved.mean)
    np.testing.assert_array_equal(loaded.obs_norm.var, saved.var)
    assert (loaded.obs_norm.clip, loaded.obs_norm.epsilon) == (saved.clip, saved.epsilon)
    model = PPO.load(ckpt, device="cpu")
    obs = sim.reset(seed=[0, 1, 2])
    for _ in range(10):
        rows = obs.reshape(-1, obs.shape[-1])
        # VecNormalize's own normalisation of the rows, then the checkpoint's deterministic action
        z = np.clip((rows - saved.mean) / np.sqrt(saved.var + saved.epsilon), -saved.clip, saved.clip)
        expected, _ = model.predict(z.astype(np.float32), deterministic=True)
        a = loaded.act(obs)
        np.testing.assert_array_equal(a.reshape(rows.shape[0], -1), expected.astype(np.float64))
        obs, *_ = sim.step(a)
    assert stress.make_batch_policy is make_batch_policy
    viewer = Viewer("target_enclosing", policy=spec, max_cycles=40)
    assert viewer.policy.obs_norm is not None
    np.testing.assert_array_equal(viewer.policy.obs_norm.mean, saved.mean)


def test_normaliser_files_are_plain_checked_arrays(tmp_path):
    """The statistics beside a zoo policy are read without pickle and checked: an object array,
    a non-finite or negative variance, a missing field or the wrong width is refused, naming the
    file."""
    from agents.policies.marl_policy import MarlObsNorm
    from agents.policies.sb3_policy import ObsNormalizer

    ckpt = tmp_path / "policy.pt"
    path = ObsNormalizer.path_for(ckpt)
    good = {"mean": np.zeros(3), "var": np.ones(3), "clip": np.float64(10.0), "epsilon": np.float64(1e-8)}
    np.savez(path, **good)
    assert ObsNormalizer.load(ckpt).check_width(3, "x") is not None
    with pytest.raises(ValueError, match="policy reads 4"):
        ObsNormalizer.load(ckpt).check_width(4, "x")
    bad = [{**good, "mean": np.array([object(), 1, 2], dtype=object)},
           {**good, "var": np.array([1, -1, 1.0])},
           {**good, "var": np.array([1, np.nan, 1])}, {k: v for k, v in good.items() if k != "clip"},
           {**good, "var": np.ones(2)}, {**good, "clip": np.float64(0)}]
    for fields in bad:
        np.savez(path, **fields)
        with pytest.raises(ValueError, match="policy.obs_norm.npz"):
            ObsNormalizer.load(ckpt)
    path.write_bytes(b"\x80\x04not a zip file")
    with pytest.raises(ValueError, match="policy.obs_norm.npz"):
        ObsNormalizer.load(ckpt)
    np.savez(path, loc=np.zeros((2, 3), np.float32), scale=np.ones((2, 3), np.float32))
    norm = MarlObsNorm.load(ckpt)
    assert norm.loc.shape == (2, 3) and norm.scale.dtype == np.float32
    for fields in [{"loc": np.zeros((2, 3)), "scale": np.zeros((2, 3))},
                   {"loc": np.zeros((2, 3)), "scale": np.ones(3)},
                   {"loc": np.array([[object()]], dtype=object), "scale": np.ones((1, 1))},
                   {"loc": np.zeros((2, 3))}]:
        np.savez(path, **fields)
        with pytest.raises(ValueError, match="policy.obs_norm.npz"):
            MarlObsNorm.load(ckpt)

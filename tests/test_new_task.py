"""The walk-through task of docs/CONTRIBUTING_TASKS.md (examples/new_task/): it passes the
same official checkers as the registered tasks, its batched rows are single envs, its
expert converges at the closed-loop rate, it plugs into the generic reproduction driver
once registered, and the code the page quotes is the code in the files.

Registered by its three files alone (its task module, its versioned module, its docs page,
copied into a copy of the package), it is one of ``mrenvs.TASKS`` with its Gymnasium id, passes
the official checkers, and appears in the benchmark, the stress suite, the docs card, rl-zoo3's
hyperparameters and the import contracts, with no other file edited.
"""

from __future__ import annotations

import functools
import json
import os
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    state_test,
)
from pettingzoo.utils.conversions import parallel_to_aec
from vector_infos import assert_same_infos

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # the example is a package under examples/, not installed
    sys.path.insert(0, str(ROOT))

import examples.new_task as new_task  # noqa: E402
from examples.new_task import consensus, consensus_reproduce, consensus_v0  # noqa: E402
from examples.new_task.consensus_expert import ConsensusExpert  # noqa: E402
from mrenvs.core.sim import BatchedSim  # noqa: E402
from mrenvs.faces.gym_env import TeamVectorEnv  # noqa: E402
from mrenvs.faces.parallel import public_info  # noqa: E402
from mrenvs.recording import vector_summaries  # noqa: E402

CONFIGS = consensus_v0.ENTRY.test_configs
DOC = ROOT / "docs" / "CONTRIBUTING_TASKS.md"


def _id(cfg: dict) -> str:
    return "-".join(f"{k}={v}" for k, v in cfg.items()) or "default"


@pytest.fixture(autouse=True)
def warnings_are_errors():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# ---- the official checkers, as tests/test_api.py runs them for the registered tasks ------
@pytest.mark.parametrize("cfg", CONFIGS, ids=_id)
def test_pettingzoo_checkers(cfg):
    parallel_api_test(consensus_v0.parallel_env(**cfg), num_cycles=200)
    parallel_seed_test(functools.partial(consensus_v0.parallel_env, **cfg), num_cycles=50)
    api_test(consensus_v0.env(**cfg), num_cycles=50)
    api_test(parallel_to_aec(consensus_v0.parallel_env(**cfg)), num_cycles=50)
    state_test(consensus_v0.env(**cfg), consensus_v0.parallel_env(**cfg))


class _Bound:
    def __init__(self, cfg: dict) -> None:
        self.parallel_env = functools.partial(consensus_v0.parallel_env, **cfg)
        self.env = functools.partial(consensus_v0.env, **cfg)


@pytest.mark.parametrize("cfg", CONFIGS, ids=_id)
def test_max_cycles_and_render(cfg):
    max_cycles_test(_Bound(cfg))
    render_test(functools.partial(consensus_v0.env, **cfg))


@pytest.fixture
def registered():
    """The example made one of ``mrenvs.TASKS`` for one test (``examples.new_task.register``,
    :func:`mrenvs.add_task_folder`: the catalogue derived again, its Gymnasium id registered as
    ``import mrenvs`` registers a packaged task's), its figure module as
    ``baselines.reproduce.consensus``; afterwards everything as it was."""
    import mrenvs
    import mrenvs.tasks
    from mrenvs.faces import policies

    saved = list(mrenvs.__path__), list(mrenvs.tasks.__path__), mrenvs.TASKS
    experts = dict(policies._FACTORIES), dict(policies._DECLARED)
    ids = set(gymnasium.registry)
    sys.modules["baselines.reproduce.consensus"] = consensus_reproduce
    try:
        assert new_task.register() == (*saved[2], "consensus")
        yield
    finally:
        mrenvs.__path__[:], mrenvs.tasks.__path__[:] = saved[0], saved[1]
        mrenvs.TASKS = mrenvs.catalog.refresh()
        assert mrenvs.TASKS == saved[2]
        for gid in set(gymnasium.registry) - ids:
            del gymnasium.registry[gid]
        del sys.modules["baselines.reproduce.consensus"]
        for registry, before in zip((policies._FACTORIES, policies._DECLARED), experts):
            registry.clear()
            registry.update(before)


@pytest.fixture
def gym_id(registered):
    """The example's team id (the first of ``ENTRY.gym_ids``), registered with the task."""
    gid = next(iter(consensus_v0.ENTRY.gym_ids))
    assert gid == "mrenvs/Consensus-v0" and gymnasium.registry[gid].kwargs == {}
    yield gid


@pytest.mark.parametrize("cfg", CONFIGS, ids=_id)
def test_gymnasium_check_env(gym_id, cfg):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(gym_id, **cfg)
    check_env(env.unwrapped)
    env.close()


def test_batch_rows_are_bit_identical_to_single_envs(gym_id):
    """The native vector env (one batch of 3) gives exactly the floats of 3 single envs run by
    Gymnasium's SyncVectorEnv (seeds ``seed + i``), through two autoresets, and the same infos:
    switching ``vectorization_mode`` changes neither a key, a dtype, a shape nor a value."""
    native = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="vector_entry_point", max_cycles=12)
    sync = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="sync", max_cycles=12)
    assert isinstance(native, TeamVectorEnv)
    o1, i1 = native.reset(seed=5)
    o2, i2 = sync.reset(seed=5)
    np.testing.assert_array_equal(o1, o2)
    assert_same_infos(i1, i2)
    rng = np.random.default_rng(1)
    summaries = 0
    for _ in range(30):
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        for k in range(4):  # observations, rewards, terminations, truncations
            np.testing.assert_array_equal(r1[k], r2[k])
        assert_same_infos(r1[4], r2[4])
        summaries += len(vector_summaries(r1[4]))
    assert summaries == 6  # two episode ends of every env, each with its summary
    native.close()
    sync.close()


# ---- the expert -------------------------------------------------------------------------
def _run_expert(steps: int, num_envs: int, seed: int = 0, **cfg):
    """Disagreement ``(steps + 1, E)``, the team means ``(steps + 1, E, d)``, the largest
    physical command and the summaries at the end."""
    sim = BatchedSim(consensus.Consensus, consensus.Consensus.Config.from_kwargs(**cfg), num_envs)
    obs = sim.reset(seed=seed)
    expert = ConsensusExpert(public_info(sim.task), num_envs=num_envs)
    delta, mean, peak = [sim.task.disagreement.copy()], [sim.task.x["position"].mean(1)], 0.0
    for _ in range(steps):
        obs, *_ = sim.step(expert.act(obs))
        delta.append(sim.task.disagreement.copy())
        mean.append(sim.task.x["position"].mean(1))
        peak = max(peak, float(np.abs(sim.last_action).max()))
    return sim, np.array(delta), np.array(mean), peak


@pytest.mark.parametrize("cfg", [{"graph": "ring", "n_agents": 5, "dim": 2},
                                 {"graph": "ring", "n_agents": 8, "dim": 3},
                                 {"graph": "complete", "n_agents": 4, "dim": 1}], ids=_id)
def test_unsaturated_expert_converges_at_the_closed_loop_rate(cfg):
    """Unsaturated, one period of (2) maps the disagreement by ``I - k dt L`` (the input is held,
    RK4 integrates (1) exactly), whose eigenvalues on it are ``1 - k dt lambda_i``, all in (0, 1)
    here. So ``(1 - k dt lambda_max)^m <= delta_m / delta_0 <= (1 - k dt lambda_2)^m <=
    exp(-k lambda_2 t_m)`` (3), the average stays, and the slowest mode sets the late rate."""
    sim, delta, mean, peak = _run_expert(120, num_envs=6, u_max=50.0, **cfg)
    task, c = sim.task, sim.task.config
    assert peak < c.u_max                                   # the protocol was never saturated
    eig = np.linalg.eigvalsh(np.diag(task.params.adjacency.sum(1)) - task.params.adjacency)
    slow, fast = 1 - c.gain * c.dt * eig[1], 1 - c.gain * c.dt * eig[-1]
    assert 0 < fast <= slow < 1
    m = np.arange(len(delta))[:, None]
    resolved = delta > 1e-8 * delta[0]    # the observations are float32: relative offsets ~1e-7
    unresolved = np.flatnonzero(~resolved.all(axis=1))
    end = min(40, int(unresolved[0]) if unresolved.size else len(delta))  # steps before: all resolved
    assert end >= 20
    ratio = delta / delta[0]
    tol = 1e-6
    assert np.all((ratio <= slow**m * (1 + tol)) | ~resolved)
    assert np.all((ratio >= fast**m * (1 - tol)) | ~resolved)
    assert np.all(slow**m <= np.exp(-c.gain * task.params.lambda_2 * c.dt * m))
    np.testing.assert_allclose(mean, np.broadcast_to(mean[0], mean.shape), rtol=0, atol=1e-5)
    late = delta[end - 9:end] / delta[end - 10:end - 1]      # the slowest mode dominates
    np.testing.assert_allclose(late, slow, rtol=2e-2 if eig[1] < eig[-1] else 1e-5)


def test_saturated_expert_settles_and_the_summary_is_the_trajectory():
    """With the default ``u_max = 1`` the protocol saturates at first, yet settles within the
    episode; the summary's statistics are those of the recorded disagreement and inputs."""
    c = consensus.ConsensusConfig()
    steps = int(round(c.episode_time or consensus.Consensus.default_episode_time) / c.dt)
    sim, delta, _, peak = _run_expert(steps - 1, num_envs=4, seed=3)
    assert peak == pytest.approx(c.u_max)                    # saturated
    summaries = sim.task.summaries(np.arange(4))
    for e, s in enumerate(summaries):
        assert s["disagreement_final"] == delta[-1, e] < c.settle_tolerance
        assert s["disagreement_max"] == delta[:, e].max()
        settled = np.flatnonzero(delta[:, e] >= c.settle_tolerance)[-1] * c.dt
        assert s["settling_time"] == pytest.approx(settled, abs=1e-12)
        assert 0 < s["control_effort"]


def test_summary_control_effort_is_the_integral_of_the_inputs():
    sim = BatchedSim(consensus.Consensus, consensus.ConsensusConfig(), 2)
    obs = sim.reset(seed=9)
    expert, effort = ConsensusExpert(public_info(sim.task), num_envs=2), np.zeros(2)
    for _ in range(30):
        obs, *_ = sim.step(expert.act(obs))
        effort += (sim.task.u**2).sum(axis=(1, 2)) * sim.task.step_dt
    np.testing.assert_allclose([s["control_effort"] for s in sim.task.summaries([0, 1])], effort,
                               rtol=1e-12)


def test_expert_rows_are_single_envs():
    batch, delta, _, _ = _run_expert(40, num_envs=3, seed=2)
    for e in range(3):
        single, alone, _, _ = _run_expert(40, num_envs=1, seed=2 + e)
        np.testing.assert_array_equal(alone[:, 0], delta[:, e])
        assert single.task.summary(0) == batch.task.summary(e)


# ---- registered in-process: the catalogue, the expert it names, the reproduction ----------
def test_generic_reproduction_runs_the_example(registered, tmp_path):
    import mrenvs
    from baselines.reproduce import draw_paper_figures, run_expert

    assert mrenvs.task_entry("consensus") is consensus_v0.ENTRY
    run = run_expert("consensus", {"episode_time": 5.0}, num_envs=2, record=True, record_every=5)
    assert run.trace["position"].shape == (11, 2, 5, 2) and run.trace["t"][-1, 0] == pytest.approx(5.0)
    assert [s["disagreement_final"] for s in run.summaries] == list(run.trace["disagreement"][-1])
    (png,) = draw_paper_figures("consensus", tmp_path, episode_time=5.0)
    assert png.name == "consensus_disagreement.png" and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_registered_example_passes_the_checkers_and_finds_its_expert_by_name(registered):
    """Through the catalogue as any task: the PettingZoo checkers on ``mrenvs.parallel_env``, and
    the expert that ``ENTRY.expert`` names (no ``baselines`` edit) drives it."""
    import baselines
    import mrenvs

    for cfg in CONFIGS:
        parallel_api_test(mrenvs.parallel_env("consensus", **cfg), num_cycles=50)
        api_test(mrenvs.aec_env("consensus", **cfg), num_cycles=20)
    assert "consensus" not in baselines.EXPERTS
    env = mrenvs.parallel_env("consensus", u_max=50.0)
    expert = baselines.make_expert(env)
    obs, _ = env.reset(seed=0)
    start = env.sim.task.disagreement[0]
    for _ in range(30):
        obs, *_ = env.step(expert.act(obs))
    assert isinstance(expert.core, ConsensusExpert) and env.sim.task.disagreement[0] < 0.1 * start


def test_the_catalogue_is_derived_from_the_versioned_modules(tmp_path):
    """Every ``<task>_v<N>`` module is a version, the highest the current one; the first tasks
    keep their order, others follow by name; nothing else is a task."""
    import mrenvs
    from mrenvs.catalog import FIRST_TASKS, discover

    assert mrenvs.TASKS == PACKAGED == FIRST_TASKS
    assert mrenvs.TASK_MODULES["delayed_sync"] == "mrenvs.delayed_sync_v1"
    assert mrenvs.TASK_VERSIONS["dislodging"] == ("mrenvs.dislodging_v0", "mrenvs.dislodging_v1")
    for name in ("zeta_v0", "alpha_v0", "alpha_v10", "alpha_v2", "dislodging_v0", "catalog", "Bad_v1",
                 "x_v", "stress"):
        (tmp_path / f"{name}.py").write_text("")
    (tmp_path / "pkg_v0").mkdir()
    (tmp_path / "pkg_v0" / "__init__.py").write_text("")
    found = discover([str(tmp_path)])
    assert list(found) == ["dislodging", "alpha", "zeta"]
    assert found["alpha"] == ("mrenvs.alpha_v0", "mrenvs.alpha_v2", "mrenvs.alpha_v10")


def test_an_entry_names_its_expert_as_module_and_class():
    import dataclasses

    with pytest.raises(ValueError, match="TaskEntry.expert must be 'package.module:Class'"):
        dataclasses.replace(consensus_v0.ENTRY, expert="examples.new_task.consensus_expert.ConsensusExpert")
    assert consensus_v0.ENTRY.expert == "examples.new_task.consensus_expert:ConsensusExpert"


#: the tasks of the package; the example joins after them
PACKAGED = ("target_enclosing", "leader_following", "manipulator_consensus", "delayed_sync", "dislodging")


@pytest.fixture(scope="module")
def in_package(tmp_path_factory):
    """A copy of the package plus the example's three files and nothing else, and the report of
    tests/new_task_in_package.py run on it (checkers, benchmark, stress suite, docs card,
    training, rl-zoo3), with the copy's benchmark and stress tables."""
    root = tmp_path_factory.mktemp("sixth")
    shutil.copytree(ROOT / "mrenvs", root / "mrenvs", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "docs" / "tasks", root / "docs" / "tasks")
    for path, source in new_task.FILES.items():
        assert not (root / path).exists(), path
        shutil.copy(source, root / path)
    env = dict(os.environ, OMP_NUM_THREADS="1", MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(root), str(ROOT)]))
    out = root / "out"
    run = subprocess.run([sys.executable, str(ROOT / "tests" / "new_task_in_package.py"), str(out)], cwd=root,
                         env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-4000:]
    return root, json.loads((out / "report.json").read_text())


def _csv(path: Path) -> list[dict]:
    import csv

    with open(path) as f:
        return list(csv.DictReader(f))


def test_three_files_make_a_task_with_its_id_that_passes_the_checkers(in_package):
    root, report = in_package
    assert Path(report["mrenvs"]).is_relative_to(root)           # the copy, not this checkout
    assert report["tasks"] == [*PACKAGED, "consensus"]             # after the packaged tasks
    assert report["module"] == "mrenvs.consensus_v0"
    assert sorted(report["gym_ids"]) == sorted(consensus_v0.ENTRY.gym_ids)
    assert report["checkers"] == "passed"


def test_three_files_make_a_task_in_the_benchmark(in_package):
    root, _ = in_package
    rows = _csv(root / "out" / "benchmark" / "benchmark.csv")
    policies = ("expert", "zero", "random")
    assert {(r["task"], r["policy"]) for r in rows} == {("consensus", p) for p in policies}
    assert {r["metric"] for r in rows} >= set(consensus_v0.ENTRY.main_metrics)
    final = {r["policy"]: float(r["mean"]) for r in rows if r["metric"] == "disagreement_final"}
    assert final["expert"] < 0.1 * final["zero"]                   # the named expert agrees


def test_three_files_make_a_task_in_the_stress_suite(in_package):
    root, report = in_package
    # derived: sensing on its obs_layout, the team size; no message loss (it declares no messages)
    assert report["conditions"] == ["obs_dropout", "obs_delay", "obs_delay_jitter", "team_size"]
    assert report["score"].startswith("delta at the end (m, lower is better)")
    rows = _csv(root / "out" / "stress" / "stress.csv")
    assert {r["condition"] for r in rows} == {"nominal", *report["conditions"]}
    assert {r["policy"] for r in rows} == {"expert", "zero"} and {r["task"] for r in rows} == {"consensus"}


def test_three_files_make_a_task_in_the_docs_and_the_training_defaults(in_package):
    root, report = in_package
    assert report["gen_tables"] == 0 and report["gen_tables_check"] == 0
    page = (root / "docs" / "tasks" / "consensus.md").read_text()
    card = page.split("<!-- end of the generated card -->")[0]
    for text in ("`mrenvs/Consensus-v0` (team)", "| `neighbour_offsets` | 2:6 | m |",
                 "| `settling_time` | first time delta stays within the tolerance | s | lower |",
                 "| `graph` | `'ring'` | `str` |"):
        assert text in card, text
    assert report["nav"] == [{"consensus": "tasks/consensus.md"}]
    # a task without a hyperparams.toml section trains on the defaults and its benchmark episodes
    assert report["training"] == {"env": {"n_agents": 8}, "num_envs": 256, "learning_rate": 3e-4}
    assert [report["rl_zoo3"][algo]["policy"] for algo in ("ppo", "sac")] == ["MlpPolicy"] * 2


@pytest.mark.marl
@pytest.mark.slow
def test_three_files_make_a_benchmarl_task_without_a_task_file(in_package):
    """BenchMARL's ``mrenvs/consensus``: the benchmark configuration, from Python and from Hydra
    (the command line's composition, an override applied), on the native batched env."""
    pytest.importorskip("benchmarl", reason="needs the marl extra and BenchMARL")
    root, _ = in_package
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=os.pathsep.join([str(root), str(ROOT)]))
    out = root / "out"
    script = ROOT / "tests" / "new_task_in_package.py"
    run = subprocess.run([sys.executable, str(script), str(out), "benchmarl"], cwd=root, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-4000:]
    report = json.loads((out / "benchmarl.json").read_text())
    assert report == {"file": False, "python": {"n_agents": 8}, "hydra": {"n_agents": 5}, "batch": [2],
                      "max_steps": 200}


def test_three_files_need_no_edit_of_the_import_contracts(in_package, tmp_path):
    """``lint-imports`` on the copy with this checkout's pyproject.toml: the versioned module takes
    its layer by the contracts' patterns; one that imported an expert would break them."""
    pytest.importorskip("importlinter")
    root, _ = in_package
    shutil.copy(ROOT / "pyproject.toml", root / "pyproject.toml")
    shutil.copytree(ROOT / "tests", root / "tests", ignore=shutil.ignore_patterns("__pycache__", "*.py[co]"),
                    dirs_exist_ok=True)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), str(ROOT)]))
    code = "import sys; from importlinter.cli import lint_imports_command as c; sys.exit(c())"
    lint = [sys.executable, "-c", code, "--no-cache"]
    kept = subprocess.run(lint, cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert kept.returncode == 0, kept.stdout[-4000:]
    versioned = root / "mrenvs" / "consensus_v0.py"
    text = versioned.read_text()
    try:
        versioned.write_text(text + "\nimport baselines  # noqa: E402,F401\n")
        broken = subprocess.run(lint, cwd=root, env=env, capture_output=True, text=True, timeout=300)
    finally:
        versioned.write_text(text)
    assert broken.returncode != 0 and "mrenvs.consensus_v0 is not allowed to import" in broken.stdout


# ---- the page quotes the files ----------------------------------------------------------
def test_the_page_quotes_the_example_verbatim():
    """Every ```py block of the page (quoted, not run; the ```python blocks run in
    tests/test_docs.py) follows a line naming its file, and appears in that file as is (a
    line ``...`` of its own separates excerpts, each in the file as is)."""
    text = DOC.read_text()
    quotes = re.findall(r"`((?:examples/new_task|mrenvs/tasks)/[\w/]+\.py)`[^\n]*\n+```py\n(.*?)^```", text,
                        re.M | re.S)
    assert sum(path.startswith("examples/") for path, _ in quotes) >= 4, \
        "the page quotes too little of the example"
    assert len(quotes) == text.count("```py\n")
    for path, block in quotes:
        for excerpt in re.split(r"^\.\.\.\n", block, flags=re.M):
            assert excerpt in (ROOT / path).read_text(), \
                f"the page's quote of {path} is not in the file:\n{excerpt}"

"""Rewards that do not pay for failing (``reward_version=1``, :mod:`mrenvs.core.failure_cost`).

For every task's current version, the constant action that ends an episode soonest scores
below the zero action kept over the whole horizon, at the default and the benchmark
configuration. The candidates are the corners of the action box (every sign pattern of a
full action), which are what end these tasks soonest: a saturated torque spins an arm up
or drives ``z`` out of the funnel within a few steps. target_enclosing and
leader_following have no failure a bounded action can reach (only a non-finite state ends
them early): there the test asserts that no candidate ends an episode early.
"""

from __future__ import annotations

import importlib
import itertools

import numpy as np
import pytest

import mrenvs
from mrenvs.core.config import ConfigError
from mrenvs.core.sim import BatchedSim

SEEDS = (0, 1)
#: tasks whose v1 charges a failure
VERSIONED = ("manipulator_consensus", "delayed_sync", "dislodging")
#: tasks where a corner of the action box ends the episode early at the default and the
#: benchmark configuration (manipulator_consensus's arms never reach the 1e4 rad/s blow-up
#: under a constant torque, over 30 s either: only on a lighter plant, :data:`LIGHT_ARMS`)
REACHABLE = ("delayed_sync", "dislodging")
#: a manipulator_consensus plant a full torque blows up within 200 steps
LIGHT_ARMS = {"plant_scale": {"mass": 0.1, "inertia": 0.1, "length": 0.1}}


def _corners(act_dim: int) -> dict[str, np.ndarray]:
    corners = {"zero": np.zeros(act_dim)}
    for signs in itertools.product((-1.0, 1.0), repeat=act_dim):
        corners["".join("+" if s > 0 else "-" for s in signs)] = np.array(signs)
    return corners


def constant_action_returns(task_cls, kwargs: dict, seeds=SEEDS) -> dict[tuple[str, int], tuple]:
    """``(candidate, seed) -> (team return, steps, failed)`` of constant normalised actions,
    one batch over every candidate and seed (each row runs until its episode ends)."""
    cfg = task_cls.Config.from_kwargs(**kwargs)
    probe = BatchedSim(task_cls, cfg, 1).task
    n, a = probe.n_agents, probe.act_high.shape[0]
    corners = _corners(a)
    names = list(corners)
    sim = BatchedSim(task_cls, cfg, len(names) * len(seeds))
    sim.reset(seed=[s for _ in names for s in seeds])
    action = np.stack([corners[k] for k in names for _ in seeds])[:, None, :].repeat(n, 1)
    e = len(action)
    ret, steps = np.zeros(e), np.zeros(e, dtype=int)
    done, failed = np.zeros(e, dtype=bool), np.zeros(e, dtype=bool)
    with np.errstate(all="ignore"):  # rows that failed keep stepping until the batch ends
        while not done.all():
            r, term, trunc = sim.advance(action)
            alive = ~done
            ret[alive] += r[alive, 0] if task_cls.name == "dislodging" else r[alive].sum(axis=1)
            steps[alive] += 1
            failed |= alive & term[:, 0]
            done |= term[:, 0] | trunc[:, 0]
    return {(k, s): (ret[i * len(seeds) + j], steps[i * len(seeds) + j], failed[i * len(seeds) + j])
            for i, k in enumerate(names) for j, s in enumerate(seeds)}


def _cases():
    for task in mrenvs.TASKS:
        entry = mrenvs.task_entry(task)
        for label, kwargs in (("default", {}), ("benchmark", dict(entry.benchmark_config))):
            # horizons of 5000-30000 steps at 1 ms: a minute or more a case
            slow = task in ("delayed_sync", "manipulator_consensus")
            yield pytest.param(task, kwargs, id=f"{task}-{label}",
                               marks=[pytest.mark.slow] if slow else [])
    benchmark = mrenvs.task_entry("manipulator_consensus").benchmark_config
    yield pytest.param("manipulator_consensus", {**benchmark, **LIGHT_ARMS},
                       id="manipulator_consensus-benchmark-light_arms", marks=[pytest.mark.slow])


@pytest.mark.parametrize(("task", "kwargs"), list(_cases()))
def test_failing_soonest_scores_below_the_zero_action_over_the_horizon(task, kwargs):
    task_cls = mrenvs.task_module(task).Task
    out = constant_action_returns(task_cls, kwargs)
    failing = {key: v for key, v in out.items() if v[2]}
    if task not in REACHABLE and "plant_scale" not in kwargs:  # nothing can pay for a failure
        assert not failing, f"{task}: {sorted(failing)} ended early"
        return
    for seed in SEEDS:
        zero_return, zero_steps, zero_failed = out[("zero", seed)]
        candidates = {k: v for (k, s), v in failing.items() if s == seed and k != "zero"}
        assert candidates, f"{task}: no corner of the action box fails (seed {seed})"
        fastest = min(candidates, key=lambda k: candidates[k][1])
        fail_return, fail_steps, _ = candidates[fastest]
        assert fail_steps <= zero_steps
        assert fail_return < zero_return, (
            f"{task} seed {seed}: {fastest} fails at step {fail_steps} with return {fail_return:.6g}, "
            f"zero action {'fails at' if zero_failed else 'survives'} {zero_steps} steps: {zero_return:.6g}")


@pytest.mark.parametrize("task", [
    "dislodging",
    pytest.param("delayed_sync", marks=[pytest.mark.slow]),
    pytest.param("manipulator_consensus", marks=[pytest.mark.slow]),
])
def test_v0_reward_still_pays_for_failing(task):
    """What v1 fixes, on v0 (its reward is unchanged): at the benchmark configuration
    (manipulator_consensus: on :data:`LIGHT_ARMS`) the fastest failure beats the zero action
    on at least one seed."""
    v0 = importlib.import_module(f"mrenvs.{task}_v0").Task
    kwargs = dict(mrenvs.task_entry(task).benchmark_config)
    if task == "manipulator_consensus":
        kwargs.update(LIGHT_ARMS)
    out = constant_action_returns(v0, kwargs)
    pays = [s for s in SEEDS if min((v[0] for (k, t), v in out.items() if t == s and v[2] and k != "zero"),
                                    default=-np.inf) > out[("zero", s)][0]]
    assert pays, f"{task}_v0: failing early no longer pays; v1's docs say it did"


def _rollout(module: str, kwargs: dict, action_fn, steps: int, seed: int = 3):
    env = importlib.import_module(module).parallel_env(**kwargs)
    obs, _ = env.reset(seed=seed)
    rows = []
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        action = {a: action_fn(rng, env.action_space(a).shape) for a in env.agents}
        obs, rew, term, trunc, _ = env.step(action)
        rows.append((np.stack(list(obs.values())), np.array(list(rew.values())), any(term.values()),
                     env.sim.task.t[0]))
        if any(term.values()) or any(trunc.values()):
            break
    task = env.sim.task
    return rows, task


@pytest.mark.parametrize("task", VERSIONED)
def test_v1_reward_is_v0_until_the_failure_then_charges_the_steps_left(task):
    """Same observations; the same reward on every step that does not fail; the failing step
    ``k`` charged ``(H - k + 1) W`` more (dislodging: v0's -1e6 clip aside)."""
    horizon = 400
    # configurations a full action fails within the horizon on (delayed_sync: ten times the
    # torque; manipulator_consensus: lighter arms)
    faster = {"manipulator_consensus": LIGHT_ARMS, "delayed_sync": {"torque_limit": 250.0}}
    kwargs = {"max_cycles": horizon, **faster.get(task, {})}
    full = lambda rng, shape: np.ones(shape, dtype=np.float32)  # noqa: E731  (fails soonest)
    v0, _ = _rollout(f"mrenvs.{task}_v0", kwargs, full, horizon)
    v1, t1 = _rollout(f"mrenvs.{task}_v1", kwargs, full, horizon)
    assert len(v0) == len(v1) and v1[-1][2], f"{task}: full action did not fail in {horizon} steps"
    bound = t1.step_cost_bound()
    for k, ((o0, r0, f0, _), (o1, r1, f1, _)) in enumerate(zip(v0, v1), start=1):
        np.testing.assert_array_equal(o0, o1)
        assert f0 == f1
        if not f1:
            np.testing.assert_array_equal(r0, r1)
            assert (r1[:1] >= -bound).all()  # the bound holds on the pursuer / every arm
        else:
            charge = (horizon - k + 1) * bound
            penalty = t1.config.failure_penalty if task == "dislodging" else 0.0  # v0's own term
            base = max(r0[0] + penalty, -bound)
            np.testing.assert_allclose(r1[0], base - penalty - charge, rtol=1e-12)


@pytest.mark.parametrize("task", VERSIONED)
def test_the_bound_holds_on_every_test_configuration(task):
    """``-W <= r <= 0`` on every step that does not fail, under random actions, for each of
    the task's test configurations (the failure cost's premise, for any configuration)."""
    entry = mrenvs.task_entry(task)
    for cfg in entry.test_configs:
        rows, t = _rollout(mrenvs.TASK_MODULES[task],
                           {**cfg, "max_cycles": 60},
                           lambda rng, shape: rng.uniform(-1, 1, shape).astype(np.float32), 60)
        bound = t.step_cost_bound()
        assert np.isfinite(bound) and bound > 0
        for _, r, failed, _ in rows:
            pursuer = r[:1] if task == "dislodging" else r
            if not failed:
                assert (pursuer <= 0).all() and (pursuer >= -bound).all(), (task, cfg)


@pytest.mark.parametrize("task", VERSIONED)
def test_reward_version_is_validated_and_v0_ids_stay_registered(task):
    import gymnasium

    cls = mrenvs.task_module(task).Task
    assert cls.version == 1 and cls.Config().reward_version == 1
    assert importlib.import_module(f"mrenvs.{task}_v0").Task.Config().reward_version == 0
    for bad in (2, -1, True, 1.0, "1"):
        with pytest.raises(ConfigError, match="reward_version"):
            cls.Config.from_kwargs(reward_version=bad)
    for gym_id in mrenvs.task_entry(task).gym_ids:
        assert gym_id.endswith("-v1") and gym_id in gymnasium.registry
        assert gym_id.replace("-v1", "-v0") in gymnasium.registry

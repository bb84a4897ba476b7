"""The stress suite (issue 22): every condition changes what it says, and nothing else.

- plant mismatch (``plant_scale``) changes the simulated trajectory but not ``env.public``;
- message loss (``message_loss``) at p = 1 delivers nothing and counts every loss, at p = 0
  reproduces the nominal run bit for bit (and counts what was sent); bursts are bursty;
- observation noise (``obs_noise``) of 0 is bit for bit nominal, > 0 is seeded-reproducible and
  touches only the named fields;
- the registry (:mod:`mrenvs.stress`): every condition at every severity is a configuration the
  env accepts and differs from the nominal one; the stress CLI writes its tables and pictures.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import mrenvs
import mrenvs.stress as stress
from baselines import make_expert
from mrenvs import ConfigError
from mrenvs.network.loss import LossSpec, MessageLoss, loss_spec

#: short rollouts: enough steps for the plant to move and the network to send
STEPS = {"target_enclosing": 40, "leader_following": 60, "manipulator_consensus": 80,
         "delayed_sync": 80, "dislodging": 60}
#: the parameter each mismatch test scales
MAIN_PARAMETER = {"target_enclosing": "wheel_radius", "leader_following": "wheel_radius",
                  "manipulator_consensus": "mass", "delayed_sync": "mass", "dislodging": "mass"}
NETWORK_TASKS = ("leader_following", "manipulator_consensus", "delayed_sync", "dislodging")
#: the observation field the noise tests perturb
NOISE_FIELD = {"target_enclosing": "e", "leader_following": "X", "manipulator_consensus": "q",
               "delayed_sync": "q", "dislodging": "v"}


def rollout(task: str, seed: int = 3, **kwargs):
    """The expert on the nominal stress configuration updated with ``kwargs``: the observations
    of every step, the final state and the env."""
    cfg = {**stress.nominal_config(task), **kwargs, "max_cycles": STEPS.get(task, 40)}
    env = mrenvs.parallel_env(task, **cfg)
    expert = make_expert(env)
    obs, _ = env.reset(seed=seed)
    expert.reset()
    seen = [np.stack([obs[a] for a in env.possible_agents])]
    infos = {}
    while env.agents:
        obs, _, _, _, infos = env.step(expert.act(obs))
        if obs:
            seen.append(np.stack([obs[a] for a in env.possible_agents]))
    task_obj = env.unwrapped.sim.task
    state = {k: np.array(v) for k, v in task_obj.x.items()}
    return np.stack(seen), state, env, infos


def same_state(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def public_equal(p, q) -> bool:
    """Two public-parameter dataclasses hold the same values (arrays and arms compared by value)."""
    for f in dataclasses.fields(p):
        x, y = getattr(p, f.name), getattr(q, f.name)
        if hasattr(x, "__dict__") and not isinstance(x, np.ndarray):  # a robot model
            # its public attributes (a private cache, e.g. the arm's parameter planes per batch
            # shape, depends on what was computed with it, not on the model)
            x = {k: v for k, v in vars(x).items() if not k.startswith("_")}
            y = {k: v for k, v in vars(y).items() if not k.startswith("_")}
            if x.keys() != y.keys() or not all(np.array_equal(x[k], y[k]) for k in x
                                               if isinstance(x[k], np.ndarray)):
                return False
        elif not np.array_equal(np.asarray(x), np.asarray(y)):
            return False
    return True


def channel(env):
    """The task's message channel (:class:`~mrenvs.core.channels.MessageChannel`: ``sent``, ``lost``)."""
    return env.unwrapped.sim.task.messages


# ---- the registry ----------------------------------------------------------------------
@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_every_condition_is_a_configuration_the_env_accepts_and_differs_from_nominal(task):
    Config = mrenvs.task_module(task).Task.Config
    nominal = Config.from_kwargs(**stress.nominal_config(task))
    conds = stress.conditions(task)
    assert len({c.name for c in conds}) == len(conds)
    # a task's own list breaks the model, the sensors and the actuators; a derived one (a task
    # without a list) at least the sensors
    assert {c.family for c in conds} >= ({"model", "sensor", "actuator"} if task in stress.OWN_CONDITIONS
                                         else {"sensor"})
    for c in conds:
        assert c.description and c.version >= 1
        for s in c.severities:
            cfg = Config.from_kwargs(**stress.config(task, c.name, s))
            assert cfg != nominal, c.label(s)
        # the nominal severity of a key that exists without the stress suite is the nominal
        # configuration itself (the new keys' nominal values are checked bit for bit below)
        if c.nominal is not None and c.family not in ("model", "sensor") and c.name != "message_loss":
            assert Config.from_kwargs(**stress.config(task, c.name, c.nominal)) == nominal, c.name


def test_unknown_tasks_and_conditions_are_refused_by_name():
    with pytest.raises(ValueError, match="nowhere"):
        stress.conditions("nowhere")
    with pytest.raises(ValueError, match="gravity_well"):
        stress.condition("dislodging", "gravity_well")


def test_the_issue_team_sizes_and_harsh_networks_are_there():
    assert stress.condition("target_enclosing", "team_size").severities == (3, 4, 9, 12)
    assert set(stress.condition("delayed_sync", "team_size").severities) == {4, 5}
    assert max(stress.condition("leader_following", "h_max").severities) > 2.4
    env = stress.make_env("manipulator_consensus", "graph_sequence", "cut_follower", max_cycles=5)
    for g in env.unwrapped.sim.task.network.graphs:
        assert not g.reachable()[3]  # follower 4 is cut off in every graph


# ---- plant mismatch ----------------------------------------------------------------------
@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_a_30_percent_mismatch_changes_the_plant_but_not_public(task):
    if task not in MAIN_PARAMETER:
        pytest.skip(f"{task} names no plant parameter to scale")
    obs0, state0, env0, _ = rollout(task)
    obs1, state1, env1, _ = rollout(task, plant_scale={MAIN_PARAMETER[task]: 1.3})
    assert np.array_equal(obs0[0], obs1[0])  # the same start
    assert not same_state(state0, state1)   # a different plant
    assert public_equal(env0.public.params, env1.public.params)  # the expert's model is the same
    _, state2, _, _ = rollout(task, plant_scale={MAIN_PARAMETER[task]: 1.0})
    assert same_state(state0, state2)  # a factor of 1 is the nominal plant, bit for bit


def test_plant_scale_refuses_unknown_parameters_and_bad_factors():
    with pytest.raises(ConfigError, match="plant_scale.*unknown plant parameter"):
        mrenvs.parallel_env("dislodging", plant_scale={"colour": 2.0})
    for bad in (0.0, -1.0, 1e308, "1.3", True):
        with pytest.raises(ConfigError, match="plant_scale"):
            mrenvs.parallel_env("delayed_sync", plant_scale={"mass": bad})
    with pytest.raises(ConfigError, match="plant_scale"):
        mrenvs.parallel_env("target_enclosing", plant_scale=1.3)


# ---- message loss -------------------------------------------------------------------------
@pytest.mark.parametrize("task", NETWORK_TASKS)
def test_loss_p0_is_bit_for_bit_nominal_and_counts_the_messages(task):
    obs0, state0, _, infos0 = rollout(task)
    obs1, state1, env1, infos1 = rollout(task, message_loss=0.0)
    assert np.array_equal(obs0, obs1) and same_state(state0, state1)
    loss = channel(env1)
    assert loss.sent.sum() > 0 and loss.lost.sum() == 0
    agent = env1.possible_agents[0]
    assert "messages_lost" not in infos0[agent] and infos1[agent]["messages_lost"] == 0.0
    # the summary counts the messages (the nominal one, which the goldens pin, has no such keys)
    nominal, lossless = infos0[agent]["episode_summary"], infos1[agent]["episode_summary"]
    assert not {"messages_sent", "messages_lost"} & set(nominal)
    assert lossless["messages_sent"] == loss.sent.sum() > 0 and lossless["messages_lost"] == 0
    assert type(lossless["messages_sent"]) is int and type(lossless["messages_lost"]) is int
    assert {k: v for k, v in lossless.items() if not k.startswith("messages_")}.keys() == nominal.keys()


@pytest.mark.parametrize("task", NETWORK_TASKS)
def test_loss_p1_delivers_nothing_and_counts_every_loss(task):
    obs, _, env, infos = rollout(task, message_loss=1.0)
    loss = channel(env)
    assert loss.sent.sum() > 0 and np.array_equal(loss.lost, loss.sent)
    # only transmissions count: the reset instant's messages (which always arrive) are not ones
    summary = infos[env.possible_agents[0]]["episode_summary"]
    assert summary["messages_lost"] == summary["messages_sent"] == loss.sent.sum() > 0
    lost_in_infos = sum(infos[a]["messages_lost"] for a in infos)
    task_obj = env.unwrapped.sim.task
    layout = env.public.obs_layout
    if task == "leader_following":  # no sample after t = 0: the sampled error stays the first one
        X = layout.get(obs, "X")
        assert np.array_equal(X[1:], np.broadcast_to(X[:1], X[1:].shape))
        assert lost_in_infos == loss.lost.sum()
    elif task == "manipulator_consensus":  # the neighbours' states stay those of t = 0
        nbr = layout.get(obs, "neighbours")
        assert np.array_equal(nbr[-1], nbr[0]) and np.any(nbr[0] != 0)
        held, now = task_obj.messages.value[0], task_obj._sent_states()[0, 0]
        assert not np.array_equal(held[0], now)  # the arms moved; their messages did not arrive
        assert lost_in_infos == loss.lost.sum()
    elif task == "delayed_sync":  # the neighbours' messages stay those of t = 0
        e_nbr = layout.get(obs, "neighbour_e")
        assert np.array_equal(e_nbr[-1], e_nbr[0])
        assert lost_in_infos == loss.lost.sum()
    else:  # dislodging: the actuator never gets a command
        assert np.all(task_obj.u_channels == 0.0)
        assert infos[env.possible_agents[0]]["messages_lost"] == loss.lost.sum()


def test_partial_loss_counts_in_the_summary_columns_and_dicts():
    """dislodging gives its summaries as columns: the counts are int columns there, ints in the
    per-env dicts, and equal the channel's own tallies; under p = 0.3 about 30 % are lost."""
    from mrenvs.core.sim import BatchedSim

    task_cls = mrenvs.task_module("dislodging").Task
    cfg = task_cls.Config.from_kwargs(**{**stress.nominal_config("dislodging"), "message_loss": 0.3})
    sim = BatchedSim(task_cls, cfg, num_envs=4)
    sim.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        sim.step(rng.uniform(-1, 1, (4, 1, 2)))
    loss = sim.task.messages
    columns = sim.task.summary_columns(np.arange(4))
    assert columns["messages_sent"].dtype.kind == "i"
    assert np.array_equal(columns["messages_sent"], loss.sent.sum(-1))
    dicts = sim.task.summaries(np.arange(4))
    assert [d["messages_lost"] for d in dicts] == loss.lost.sum(-1).tolist()
    sent, lost = sum(d["messages_sent"] for d in dicts), sum(d["messages_lost"] for d in dicts)
    assert sent > 300 and abs(lost / sent - 0.3) < 0.08


def test_bernoulli_and_burst_losses_have_the_configured_statistics():
    sending = np.ones((4, 500), dtype=bool)
    rngs = [np.random.default_rng(s) for s in range(4)]

    def lost_fraction_and_runs(spec: LossSpec, slots: int = 400):
        loss = MessageLoss(spec, 4, 500)
        loss.reset(np.arange(4), rngs)
        history = np.array([~loss.transmit(sending) for _ in range(slots)])  # (T, E, edges) lost
        changes = np.count_nonzero(np.diff(history.astype(int), axis=0) == 1)  # runs of losses started
        return loss.lost.sum() / loss.sent.sum(), history.sum() / max(changes, 1)

    frac, _ = lost_fraction_and_runs(LossSpec(p=0.3))
    assert abs(frac - 0.3) < 0.01
    frac_b, run_b = lost_fraction_and_runs(LossSpec(p=0.0, burst_start=0.05, burst_end=0.2))
    assert abs(frac_b - 0.05 / 0.25) < 0.02        # the stationary fraction of slots in a burst
    assert 4.0 < run_b < 6.0                       # mean burst length 1 / burst_end = 5 slots
    _, run_p = lost_fraction_and_runs(LossSpec(p=0.2))
    assert run_p < 1.5                             # independent drops come alone


def test_loss_specs_are_validated_by_name():
    assert loss_spec(None) is None and loss_spec(0.25) == LossSpec(p=0.25)
    for bad in (1.5, -0.1, "0.1", {"q": 0.1}, {"p": float("nan")}, {"burst_start": 0.1, "burst_end": 0.0}):
        with pytest.raises(ConfigError, match="message_loss"):
            mrenvs.parallel_env("leader_following", message_loss=bad)


def test_lossy_noisy_batch_rows_are_single_envs():
    from mrenvs.core.sim import BatchedSim

    kwargs = {**stress.nominal_config("leader_following"), "message_loss": {"p": 0.2, "burst_start": 0.1},
              "obs_noise": {"X": 0.05}, "max_cycles": 30}
    task_cls = mrenvs.task_module("leader_following").Task
    cfg = task_cls.Config.from_kwargs(**kwargs)
    batch = BatchedSim(task_cls, cfg, num_envs=3)
    obs_b = [batch.reset(seed=5)]
    singles = [BatchedSim(task_cls, cfg, num_envs=1) for _ in range(3)]
    obs_s = [[s.reset(seed=5 + i)] for i, s in enumerate(singles)]
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, (3, 3, 2))
        obs_b.append(batch.step(a)[0])
        for i, s in enumerate(singles):
            obs_s[i].append(s.step(a[i:i + 1])[0])
    for i in range(3):
        assert np.array_equal(np.stack(obs_b)[:, i], np.stack(obs_s[i])[:, 0])
    assert np.array_equal(batch.task.messages.lost, np.concatenate([s.task.messages.lost for s in singles]))


# ---- observation noise -------------------------------------------------------------------
@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_observation_noise_zero_is_nominal_and_positive_is_seeded(task):
    field = NOISE_FIELD.get(task) or mrenvs.parallel_env(task).public.obs_layout.names[0]
    obs0, state0, env, _ = rollout(task)
    obs_zero, state_zero, _, _ = rollout(task, obs_noise={field: 0.0})
    assert np.array_equal(obs0, obs_zero) and same_state(state0, state_zero)
    noisy = {field: 0.01}
    obs1, state1, _, _ = rollout(task, obs_noise=noisy)
    obs2, state2, _, _ = rollout(task, obs_noise=noisy)
    assert np.array_equal(obs1, obs2) and same_state(state1, state2)  # seeded
    obs3, _, _, _ = rollout(task, seed=4, obs_noise=noisy)
    obs4, _, _, _ = rollout(task, seed=4)
    assert not np.array_equal(obs3[0] - obs4[0], obs1[0] - obs0[0])  # another seed, other noise
    layout = env.public.obs_layout
    cols = np.zeros(layout.width, dtype=bool)
    cols[layout.slice(field)] = True
    first0, first1 = obs0[0], obs1[0]  # the same start: only the named field differs
    assert np.array_equal(first0[..., ~cols], first1[..., ~cols])
    diff = (first1 - first0)[..., cols]
    assert np.all(diff != 0) and np.abs(diff).max() < 0.01 * 6


def test_observation_noise_refuses_unknown_fields_and_bad_deviations():
    with pytest.raises(ConfigError, match="obs_noise.*unknown observation field 'range'"):
        mrenvs.parallel_env("target_enclosing", obs_noise={"range": 0.1})
    for bad in (-0.1, float("inf"), "0.1", ()):
        with pytest.raises(ConfigError, match="obs_noise"):
            mrenvs.parallel_env("delayed_sync", obs_noise={"q": bad})
    with pytest.raises(ConfigError, match="obs_noise"):
        mrenvs.parallel_env("target_enclosing", obs_noise={"e": (0.1, 0.2, 0.3)})  # e has 2 columns


# ---- the other conditions do what they say ----------------------------------------------------
def test_disturbance_amplitude_and_start_spread_change_the_exosystem_and_the_starts():
    env = stress.make_env("target_enclosing", "disturbance_amplitude", 5.0, max_cycles=2)
    env.reset(seed=0)
    nominal = mrenvs.parallel_env("target_enclosing", **{**stress.nominal_config("target_enclosing"),
                                                          "max_cycles": 2})
    nominal.reset(seed=0)
    z, z0 = env.unwrapped.sim.task.x["z"], nominal.unwrapped.sim.task.x["z"]
    assert np.allclose(z, 5.0 * z0)
    wide = stress.make_env("target_enclosing", "start_spread", 20.0, max_cycles=2)
    wide.reset(seed=0)
    assert np.abs(wide.unwrapped.sim.task.x["pose"][..., :2]).max() > 5.0


# ---- the benchmark -------------------------------------------------------------------------
def test_the_stress_cli_writes_tables_heatmaps_and_curves(tmp_path):
    from agents.evaluation import stress as bench

    doc = tmp_path / "STRESS.md"
    doc.write_text(f"# x\n\n{bench.TABLE_START}\nSTALE-TABLES\n{bench.TABLE_END}\ntail\n")
    bench.main(["--tasks", "leader_following", "--conditions", "message_loss", "--episodes", "2",
                "--max-cycles", "200", "--out", str(tmp_path / "out"), "--doc", str(doc)])
    rows = list(__import__("csv").DictReader(open(tmp_path / "out" / "stress.csv")))
    labels = {r["label"] for r in rows}
    assert labels == {"nominal"} | {f"message_loss={p:g}" for p in (0.1, 0.3, 0.6, 0.9)}
    assert {r["policy"] for r in rows} == {"expert", "zero", "random"}
    lost = {r["label"]: float(r["lost_fraction"]) for r in rows if r["policy"] == "expert"}
    assert 0.75 < lost["message_loss=0.9"] <= 1.0 and lost["message_loss=0.1"] < 0.3
    for name in ("stress_leader_following_heatmap.png", "stress_leader_following_degradation.png",
                 "stress.md"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    text = doc.read_text()
    assert "STALE-TABLES" not in text and text.endswith("tail\n")
    assert text.index("## The answer") < text.index("### leader_following")  # the answer first
    assert "**leader_following**: the expert fails" in text and "](out/leader_following.md)" in text
    page = (tmp_path / "out" / "leader_following.md").read_text()
    assert "| message_loss=0.9 | network |" in page  # every cell, on the task's page
    assert "| `loss_bursts` | network |" in page  # the registry's catalogue
    assert "](stress_leader_following_heatmap.png)" in page  # the pictures, linked from the page
    assert "earlier run" not in page  # rows of the current suite
    (tmp_path / "out" / "stress.md").unlink()
    bench.main(["--tasks", "leader_following", "--out", str(tmp_path / "out"), "--doc", str(doc),
                "--from-csv"])
    assert doc.read_text() == text and (tmp_path / "out" / "stress.md").is_file()  # redrawn, not rerun
    assert (tmp_path / "out" / "leader_following.md").read_text() == page


def test_the_stress_cli_refuses_unknown_conditions(capsys):
    from agents.evaluation import stress as bench

    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--tasks", "dislodging", "--conditions", "gravity_well"])
    assert exit_info.value.code == 2 and "gravity_well" in capsys.readouterr().err


# ---- learned policies in the suite ----------------------------------------------------------
def _headline_methods(task: str) -> list[str]:
    """The zoo methods of ``task`` that ``--policies zoo`` stands for: those at the headline
    budget (a matched-budget method, ``<algo>_<mode>_<budget>``, is named one by one)."""
    from agents.policies import zoo
    from agents.reporting.lineup import HEADLINE, matched_budget

    methods = [m for m in zoo.methods(task) if matched_budget(f"zoo:{task}/{m}") == HEADLINE]
    assert methods, f"{task}'s zoo has no method at the headline budget"
    return methods


def _zoo_task_with(*methods_needed: str) -> str:
    """A task whose zoo holds every method named (the zoo grows as trainings finish)."""
    from agents.policies import zoo

    for task in ("leader_following", "target_enclosing", *mrenvs.TASKS):
        if zoo.methods(task) and set(methods_needed) <= set(zoo.methods(task)):
            return task
    pytest.skip(f"no task's zoo holds {methods_needed}")


@pytest.mark.parametrize("method", ["ppo_shared", "recurrent_ppo_shared", "ppo_residual"])
def test_fast_inference_gives_sb3_predicts_actions(method):
    """agents.policies.sb3_policy.actor_mean is SB3's predict(deterministic=True), bit for bit, on a rollout
    (a recurrent policy's state carried between calls, one env restarted mid-way)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from agents.policies.specs import make_batch_policy
    from agents.policies.zoo import seed_folders
    from mrenvs.core.sim import BatchedSim
    from mrenvs.faces.parallel import public_info

    torch.set_num_threads(1)
    task = _zoo_task_with(method)
    seed = seed_folders(task, method)[-1].name
    task_cls = mrenvs.task_module(task).Task
    sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(**stress.nominal_config(task)), num_envs=3)
    public = public_info(sim.task)
    fast, slow = (make_batch_policy(f"zoo:{task}/{method}/{seed}", public, 3, 0) for _ in range(2))
    assert fast.fast
    slow.fast = False  # SB3's predict
    obs = sim.reset(seed=[0, 1, 2])
    for step in range(40):
        if step == 20:
            fast.reset(np.array([1]))
            slow.reset(np.array([1]))
        a = fast.act(obs)
        np.testing.assert_array_equal(a, slow.act(obs))
        obs, *_ = sim.step(a)


def test_zoo_specs_expand_per_task():
    from agents.evaluation.stress import short_name, task_policies
    from agents.policies import zoo

    task = _zoo_task_with()
    rows = dict(task_policies(["expert", "zoo", "random"], task))
    methods = _headline_methods(task)
    assert list(rows) == ["expert", *(f"zoo:{task}/{m}" for m in methods), "random"]
    for m in methods:  # every seed of the method, in seed order
        assert rows[f"zoo:{task}/{m}"] == zoo.expand(f"zoo:{task}/{m}")
    # a zoo spec runs on its own task only; a task without a zoo skips the shorthand
    other = next(t for t in mrenvs.TASKS if t != task)
    assert [n for n, _ in task_policies([f"zoo:{task}/{methods[0]}", "zero"], other)] == ["zero"]
    bare = [t for t in mrenvs.TASKS if not zoo.methods(t)]
    if bare:
        assert task_policies(["zoo", "zero"], bare[0]) == [("zero", ["zero"])]
    assert short_name(f"zoo:{task}/{methods[0]}") == f"zoo:{methods[0]}"
    assert short_name("expert:post_T=hold") == "expert:post_T=hold"


def test_member_episodes_all_or_spread():
    from agents.evaluation.stress import member_episodes

    assert member_episodes(2, [0, 1, 2], False) == [[0, 1, 2], [0, 1, 2]]
    assert member_episodes(5, list(range(8)), True) == [[0, 5], [1, 6], [2, 7], [3], [4]]
    assert member_episodes(3, [7], True) == [[7], [], []]


def test_pooled_expert_leaves_every_row_as_it_runs_alone():
    """One expert core serves the expert row and every residual seed: each row's episodes are
    exactly those it has when run alone (so adding learned rows changes no expert number)."""
    pytest.importorskip("stable_baselines3")
    from agents.evaluation.stress import run_cell, task_policies

    task = _zoo_task_with("ppo_residual")
    kwargs = {**stress.nominal_config(task), "max_cycles": 60}
    seeds = [0, 1]
    wanted = ("expert", f"zoo:{task}/ppo_residual")
    rows = [r for r in task_policies(["expert", "zoo"], task) if r[0] in wanted]
    residual = rows[1][1][:2]
    together, _ = run_cell(task, kwargs, [rows[0], (rows[1][0], residual)], seeds)
    alone, _ = run_cell(task, kwargs, [rows[0]], seeds)
    assert together["expert"] == alone["expert"]
    for k, spec in enumerate(residual):  # each seed's block, as that seed alone
        single, _ = run_cell(task, kwargs, [(spec, [spec])], seeds)
        assert together[rows[1][0]][k * len(seeds):(k + 1) * len(seeds)] == single[spec]
    spread, _ = run_cell(task, kwargs, [(rows[1][0], residual)], [0, 1, 2], spread=True)
    first, _ = run_cell(task, kwargs, [(residual[0], residual[:1])], [0, 2])
    assert [spread[rows[1][0]][i] for i in (0, 1)] == first[residual[0]]  # seed_0 drives episodes 0 and 2


def test_the_stress_cli_runs_zoo_rows(tmp_path):
    pytest.importorskip("stable_baselines3")
    import csv

    from agents.evaluation import stress as bench
    from agents.policies import zoo

    task = _zoo_task_with()
    cond = stress.conditions(task)[0]
    out = tmp_path / "out"
    for spread, episodes, most in ((False, 2, None), (True, 3, None), (False, 2, 1)):
        bench.main(["--tasks", task, "--conditions", cond.name, "--episodes", str(episodes),
                    "--max-cycles", "20", "--policies", "expert,zoo,zero", "--out", str(out), "--no-plots"]
                   + ["--spread-seeds"] * spread + ["--zoo-seeds", str(most)] * (most is not None))
        rows = list(csv.DictReader(open(out / "stress.csv")))
        names = list(dict.fromkeys(r["policy"] for r in rows))
        assert names == ["expert", *(f"zoo:{task}/{m}" for m in _headline_methods(task)), "zero"]
        for r in rows:
            learned = r["policy"].startswith("zoo:")
            n_seeds = len(zoo.seed_folders(task, r["policy"].split("/")[-1])) if learned else 1
            if spread:
                n_seeds = min(n_seeds, episodes)
            if most is not None:
                n_seeds = min(n_seeds, most)
            assert int(r["seeds"]) == n_seeds and int(r["distinct_episodes"]) == episodes
            assert int(r["episodes"]) == (episodes if spread else n_seeds * episodes)
        assert {r["label"] for r in rows} == {"nominal"} | {cond.label(s) for s in cond.severities}
        text = (out / "stress.md").read_text()
        assert all(f"| zoo:{m} |" in text for m in _headline_methods(task))  # the table's columns
        assert "`zoo:` columns" in text and ("seed i mod seeds" in text) == spread


def test_the_stress_cli_refuses_bad_zoo_specs(capsys):
    from agents.evaluation import stress as bench
    from agents.policies import zoo

    task = _zoo_task_with()
    other = next(t for t in mrenvs.TASKS if t != task)
    first = zoo.methods(task)[0]
    bad = [(["--tasks", other, "--policies", f"zoo:{task}/{first}"], "not among --tasks"),
           (["--tasks", task, "--policies", f"zoo:{task}/no_such_method"], "no_such_method"),
           (["--tasks", task, "--policies", f"zoo,zoo:{task}/{first}"], "twice")]
    for argv, message in bad:
        with pytest.raises(SystemExit) as exit_info:
            bench.main(argv + ["--conditions", stress.conditions(task)[0].name])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err


def test_learned_rows_act_at_their_training_action_repeat(tmp_path, monkeypatch):
    """A policy trained with action_repeat = k runs in its own batch with that key (the cell's
    conditions otherwise unchanged); the other rows keep the cell's configuration."""
    pytest.importorskip("stable_baselines3")
    import json
    import shutil

    from agents.evaluation import stress as bench
    from agents.policies import zoo

    task = "leader_following"
    if "ppo_shared" not in zoo.methods(task):
        pytest.skip("no leader_following/ppo_shared in the zoo")
    source = zoo.seed_folders(task, "ppo_shared")[0]
    dest = tmp_path / "zoo" / task / "ppo_shared" / source.name
    shutil.copytree(source, dest)
    cfg = json.loads((dest / "config.json").read_text())
    cfg["env"]["action_repeat"] = 2
    (dest / "config.json").write_text(json.dumps(cfg))
    monkeypatch.setenv("MRENVS_ZOO", str(tmp_path / "zoo"))
    spec = f"zoo:{task}/ppo_shared/{source.name}"
    assert bench.trained_action_repeat(spec) == 2 and bench.trained_action_repeat("expert") is None
    rows = bench.task_policies(["expert", "zoo"], task)
    assert {k: [n for n, _ in v] for k, v in bench.interface_groups(rows).items()} == {
        None: ["expert"], 2: [f"zoo:{task}/ppo_shared"]}
    cond = stress.condition(task, "message_loss")
    got = bench.run_task(task, ["expert", "zoo"], [0, 1], ["message_loss"], log=lambda _: None, max_cycles=12)
    kwargs = {**stress.config(task, "message_loss", cond.severities[-1]), "max_cycles": 12}
    learned, _ = bench.run_cell(task, {**kwargs, "action_repeat": 2}, rows[1:], [0, 1])
    expert, _ = bench.run_cell(task, kwargs, rows[:1], [0, 1])
    last = {r["policy"]: r for r in got if r["label"] == cond.label(cond.severities[-1])}
    for name, episodes in {**learned, **expert}.items():
        assert last[name]["mean"] == pytest.approx(np.mean([e.metric for e in episodes]), rel=0, abs=0)
    assert learned[rows[1][0]] != bench.run_cell(task, kwargs, rows[1:], [0, 1])[0][rows[1][0]]


def test_variants_stands_for_the_benchmarks_expert_variants():
    from agents.evaluation.stress import task_policies
    from agents.reporting.lineup import EXTRA_EXPERTS

    rows = task_policies(["expert", "variants", "zero"], "manipulator_consensus")
    assert [name for name, _ in rows] == ["expert", *EXTRA_EXPERTS["manipulator_consensus"], "zero"]
    assert [name for name, _ in task_policies(["expert", "variants"], "leader_following")] == ["expert"]


def test_an_episode_that_ended_early_scores_by_its_metrics_rule():
    """The score of an early-ended episode is the cell's worst (a policy that quits at once does
    not beat the expert), or left out where the metric is conditional on success."""
    from agents.evaluation.stress import Episode, failure_aware, summarise

    cell = {"expert": [Episode(0.3, False), Episode(0.5, False)],
            "quitter": [Episode(0.0, True, ended_early=True), Episode(float("nan"), True, ended_early=True)]}
    scored = failure_aware("target_enclosing", cell)
    assert list(scored["quitter"]) == [0.5, 0.5] and list(scored["expert"]) == [0.3, 0.5]
    row = summarise("target_enclosing", "quitter", "nominal", "nominal", None, "nominal", cell["quitter"],
                    0.0, values=scored["quitter"])
    assert row["mean"] == 0.5 and row["failure_rate"] == 1.0
    scored = failure_aware("dislodging", {"a": [Episode(0.1, True, ended_early=True), Episode(0.2, False)]})
    assert np.isnan(scored["a"][0]) and scored["a"][1] == 0.2


def test_a_row_of_several_seeds_has_seed_level_statistics():
    """A zoo row's mean is the mean over its seeds and its interval the hierarchical
    seed-then-episode bootstrap's (agents.reporting.statistics.mean_estimate): with two seeds
    that disagree, wider than the interval that takes the pooled episodes as the units; a row
    of one seed keeps its episodes as the unit."""
    from agents.evaluation.stress import Episode, summarise
    from agents.reporting.statistics import mean_estimate

    values = np.array([0.10, 0.11, 0.12, 0.13, 0.50, 0.52, 0.54, 0.56])  # seed 0, then seed 1
    episodes = [Episode(float(v), False) for v in values]
    two = summarise("leader_following", "zoo:x", "nominal", "nominal", None, "nominal", episodes, 0.0,
                    seeds=2, distinct=4)
    est = mean_estimate(values.reshape(2, 4))
    assert (two["mean"], two["ci_low"], two["ci_high"]) == (est.value, est.low, est.high)
    assert [float(v) for v in two["seed_means"].split(";")] == pytest.approx([0.115, 0.53])
    pooled = summarise("leader_following", "zoo:x", "nominal", "nominal", None, "nominal", episodes, 0.0)
    assert pooled["seed_means"] == "" and pooled["mean"] == pytest.approx(two["mean"])
    assert two["ci_high"] - two["ci_low"] > pooled["ci_high"] - pooled["ci_low"]


def test_the_stress_answer_compares_each_cell_with_the_experts_mean():
    """A cell is better than the expert's where its interval lies wholly below the expert's
    mean, worse wholly above, ≈ around it; a policy breaks where half its episodes fail."""
    from agents.reporting.stress_summary import breaking_points, counts, verdict

    def row(policy, label, mean, lo, hi, failed=0.0):
        return {"task": "leader_following", "policy": policy,
                "condition": "nominal" if label == "nominal" else "c",
                "label": label, "mean": mean, "ci_low": lo, "ci_high": hi, "failure_rate": failed, "seeds": 1}

    rows = [row("expert", "nominal", 1.0, 0.9, 1.1), row("expert", "c=1", 2.0, 1.5, 2.5, 0.5),
            row("expert", "c=2", 3.0, 2.0, 4.0), row("zoo:a", "nominal", 1.0, 0.5, 1.5),
            row("zoo:a", "c=1", 1.0, 0.5, 1.9), row("zoo:a", "c=2", 3.5, 3.1, 3.9, 0.25)]
    assert verdict(rows[4], rows[1]) == "better" and verdict(rows[5], rows[2]) == "worse"
    assert verdict(row("zoo:a", "c=2", 3.5, 2.9, 3.9), rows[2]) == "same"
    assert verdict(row("zoo:a", "c=2", float("nan"), float("nan"), float("nan")), rows[2]) == "n/a"
    assert counts(rows, "zoo:a") == {"better": 1, "same": 0, "worse": 1, "n/a": 0}
    assert breaking_points(rows, "expert") == ["c=1"] and breaking_points(rows, "zoo:a") == []
    # a score conditional on success: failing more often than the expert is worse, whatever the score
    assert verdict(row("zoo:a", "c=2", 1.0, 0.9, 1.1, 0.5), rows[2], on_success=True) == "worse"
    assert verdict(row("zoo:a", "c=2", 1.0, 0.9, 1.1, 0.0), rows[2], on_success=True) == "better"
    nan = float("nan")
    assert verdict(row("zoo:a", "c=2", 9.0, 8.0, 9.5, 0.5), row("expert", "c=2", nan, nan, nan, 1.0),
                   on_success=True) == "better"


def test_merge_keeps_the_tasks_not_rerun_in_registry_order():
    from agents.evaluation.stress import merged

    old = [{"task": t, "policy": "expert", "v": "old"}
           for t in ("dislodging", "leader_following", "target_enclosing")]
    new = [{"task": "leader_following", "policy": p, "v": "new"} for p in ("expert", "zero")]
    rows = merged(old, new)
    assert [(r["task"], r["v"]) for r in rows] == [("target_enclosing", "old"), ("leader_following", "new"),
                                                   ("leader_following", "new"), ("dislodging", "old")]
    assert [r["policy"] for r in rows if r["task"] == "leader_following"] == ["expert", "zero"]


# ---- conditions and scores from the tasks' declarations -------------------------------------
@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_derived_conditions_follow_the_declarations_and_are_configurations(task):
    """What a task without a list of its own would get: sensing on its obs_layout for every task,
    message loss exactly where it declares messages, its plant parameters, its team size."""
    Config = mrenvs.task_module(task).Task.Config
    nominal = Config.from_kwargs(**stress.nominal_config(task))
    derived = {c.name: c for c in stress.derived_conditions(task)}
    assert {"obs_dropout", "obs_delay", "obs_delay_jitter"} <= set(derived)
    assert ("message_loss" in derived) == ("loss_bursts" in derived) == (task in NETWORK_TASKS)
    assert task not in MAIN_PARAMETER or MAIN_PARAMETER[task] in derived
    for c in derived.values():
        for s in c.severities:
            assert Config.from_kwargs(**{**stress.nominal_config(task), **c.config(s)}) != nominal, c.label(s)


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_scores_take_unit_and_direction_from_the_metric_declaration(task):
    """A score states no unit or direction of its own: its description is made from the task's
    Metric declaration, and its failure bound reads the declared direction."""
    score = stress.score(task)
    metric = mrenvs.task_entry(task).metric(score.metric)
    assert metric.unit != "unit not declared"
    assert score.description.startswith(f"{metric.label} ({metric.unit}, {metric.direction} is better)")
    assert not {f.name for f in dataclasses.fields(score)} & {"unit", "direction", "lower_is_better"}
    assert "lower" not in score.why and "higher" not in score.why and f"({metric.unit})" not in score.why
    if score.bound is not None:
        assert score.failure({score.metric: 2 * score.bound}) and not score.failure({score.metric: 0.0})
    assert score.failure({flag: True for flag in score.flags}) == bool(score.flags)

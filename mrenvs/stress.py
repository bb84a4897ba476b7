"""Named stress conditions: every task beyond its paper's assumptions, with a severity scale.

Each expert passes its paper's case; its guarantees rest on assumptions (an exact model,
bounded delays and sampling intervals, no lost messages, a connected graph, the paper's team
and ranges). A :class:`Condition` breaks one of them, by a documented amount: it is a function
from a severity to the environment keywords that realise it, applied on top of the task's
benchmark configuration (``mrenvs.task_entry(task).benchmark_config``, the seeded random
starts the benchmark uses), so a condition at any severity is an ordinary configuration the
environment accepts::

    import mrenvs.stress as stress

    for c in stress.conditions("leader_following"):
        print(c.name, c.severities, c.description)
    env = stress.make_env("leader_following", "message_loss", 0.3)   # 30 % of the samples lost
    stress.config("target_enclosing", "wheel_radius", 1.3)           # the keywords

The families: ``model`` (plant parameters the expert does not know: ``plant_scale``, which
leaves ``env.public`` alone), ``sensor`` (Gaussian noise on named observation fields, in their
physical units: ``obs_noise``), ``actuator`` (tighter input limits), ``network`` (longer
sampling intervals, larger delays, message loss on graph edges: ``message_loss``, switching
graphs without the paper's connectivity), ``team`` (team sizes nobody trained on),
``initial`` (starts outside the paper's ranges) and ``disturbance`` (other shapes and
amplitudes). The conditions of every task and what each breaks are tabulated in
docs/STRESS.md; ``python -m agents.evaluation.stress`` runs every policy on all of them.

A task that lists no conditions here gets :func:`derived_conditions`, from what it declares
(its ``obs_layout``, its messages, ``plant_scale`` and ``PLANT_PARAMETERS``, ``n_agents``), and
is scored by its first main metric (:func:`score`); units and directions always come from the
task's :class:`~mrenvs.core.metrics.Metric` declarations.

Versioning: :data:`VERSION` is the registry's; a condition whose meaning changes gets a new
``version`` (and the registry a new :data:`VERSION`), so results name what they ran.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from . import catalog
from .catalog import task_entry, task_module
from .core.config import ConfigError
from .core.metrics import Metric

#: the registry's version (bumped whenever a condition's meaning changes)
VERSION = 1

#: the severities of a plant-parameter factor: -50 %, -30 %, -10 %, +10 %, +30 %, +50 %
MISMATCH = (0.5, 0.7, 0.9, 1.1, 1.3, 1.5)

#: the severities of a secondary plant parameter: -30 %, +30 %
MISMATCH_SECONDARY = (0.7, 1.3)

#: families of conditions, in the order the tables list them
FAMILIES = ("model", "sensor", "actuator", "network", "team", "initial", "disturbance")


@dataclasses.dataclass(frozen=True)
class Condition:
    """One named stress condition of one task.

    ``build(severity)`` returns the env keywords (added to the task's benchmark configuration);
    ``severities`` are the values the stress benchmark runs, ``nominal`` the severity that is
    the benchmark's own configuration (``None`` where no severity is: a categorical condition),
    ``unit`` what a severity counts (``"x"`` for factors).
    """

    name: str
    task: str
    family: str
    description: str
    severities: tuple[Any, ...]
    build: Callable[[Any], dict[str, Any]]
    unit: str = ""
    nominal: Any = None
    version: int = 1

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"condition {self.name!r}: family must be one of {FAMILIES}, "
                             f"got {self.family!r}")
        if not self.severities:
            raise ValueError(f"condition {self.name!r}: no severities")

    def config(self, severity: Any) -> dict[str, Any]:
        """The env keywords of ``severity`` (the benchmark configuration not included)."""
        return self.build(severity)

    def label(self, severity: Any) -> str:
        """``"name=severity unit"``, the column name of tables and heatmaps."""
        value = f"{severity:g}" if isinstance(severity, float) else str(severity)
        return f"{self.name}={value}{self.unit}"


# ---- builders ---------------------------------------------------------------------
def _scale(parameter: str) -> Callable[[float], dict[str, Any]]:
    return lambda s: {"plant_scale": {parameter: float(s)}}


def _noise(*fields: str) -> Callable[[float], dict[str, Any]]:
    return lambda std: {"obs_noise": {f: float(std) for f in fields}}


def _key(name: str, cast: Callable[[Any], Any] = float) -> Callable[[Any], dict[str, Any]]:
    return lambda v: {name: cast(v)}


def _bernoulli(p: float) -> dict[str, Any]:
    return {"message_loss": {"p": float(p)}}


def _bursts(mean_length: float) -> dict[str, Any]:
    """Gilbert-Elliott bursts of ``mean_length`` slots (every message of a burst lost), 20 % of
    the slots in a burst on average, and 1 % independent drops outside them."""
    end = 1.0 / float(mean_length)
    return {"message_loss": {"p": 0.01, "burst_start": end / 4.0, "burst_end": end, "p_burst": 1.0}}


def _mismatch(task: str, parameter: str, what: str, severities: tuple[float, ...] = MISMATCH) -> Condition:
    return Condition(parameter, task, "model",
                     f"the simulated {what} times the factor; the expert's model (env.public) keeps "
                     f"the nominal value", severities, _scale(parameter), "x", 1.0)


def _loss(task: str, edges: str) -> list[Condition]:
    return [
        Condition("message_loss", task, "network",
                  f"independent Bernoulli drops of every message on {edges}, probability p; a receiver "
                  f"keeps the last message it got", (0.1, 0.3, 0.6, 0.9), _bernoulli, "", 0.0),
        Condition("loss_bursts", task, "network",
                  f"Gilbert-Elliott bursts on {edges}: mean burst length in slots (a fifth of the time "
                  f"in bursts, every message of a burst lost, 1 % drops outside them)",
                  (5.0, 20.0, 100.0), _bursts, " slots"),
    ]


# ---- the conditions of every task ---------------------------------------------------------
def _target_enclosing() -> list[Condition]:
    t = "target_enclosing"
    return [
        _mismatch(t, "wheel_radius", "wheel radius (v and omega scale with it)"),
        _mismatch(t, "axle_length", "axle length (omega scales with its inverse)", MISMATCH_SECONDARY),
        Condition("range_noise", t, "sensor", "Gaussian noise (m) on the body-frame target error e",
                  (0.02, 0.1, 0.3), _noise("e"), " m", 0.0),
        Condition("angle_noise", t, "sensor", "Gaussian noise (rad) on the four separation angles",
                  (0.02, 0.1, 0.3), _noise("phi_pp", "phi_p", "phi_m", "phi_mm"), " rad", 0.0),
        Condition("speed_limits", t, "actuator",
                  "v_max and omega_max times the factor (the expert peaks at 4.33 m/s and 7.60 rad/s "
                  "of 6 and 10)", (0.6, 0.3, 0.15),
                  lambda s: {"v_max": 6.0 * s, "omega_max": 10.0 * s}, "x", 1.0),
        Condition("team_size", t, "team", "number of robots (the paper has 6)", (3, 4, 9, 12),
                  _key("n_agents", int), "", 6),
        Condition("start_spread", t, "initial",
                  "random starts uniform in [-w, w]^2 m (the benchmark draws w = 5)", (10.0, 20.0),
                  _key("start_half_width"), " m", 5.0),
        Condition("disturbance_amplitude", t, "disturbance",
                  "the exosystem disturbances times the factor (their frequencies, which the "
                  "expert knows, unchanged)", (2.0, 5.0, 10.0), _key("disturbance_scale"), "x", 1.0),
    ]


def _leader_following() -> list[Condition]:
    t = "leader_following"
    return [
        _mismatch(t, "wheel_radius", "wheel radius (v and w scale with it)"),
        _mismatch(t, "axle_length", "axle length (w scales with its inverse)", MISMATCH_SECONDARY),
        Condition("error_noise", t, "sensor",
                  "Gaussian noise on the sampled formation error X (m, m, rad)", (0.01, 0.05, 0.2),
                  _noise("X"), "", 0.0),
        Condition("input_box", t, "actuator", "the input box u_max = (u, u) (the paper's 0.3)",
                  (0.15, 0.08, 0.04), lambda u: {"u_max": (float(u), float(u))}, "", 0.3),
        Condition("h_max", t, "network",
                  "the longest sampling interval (s; random intervals up to it; the paper's 0.8, the "
                  "expert's guarantee ends at 2.4)", (1.6, 2.4, 3.2, 4.0), _key("h_max"), " s", 0.8),
        *_loss(t, "the leader -> follower sampled links"),
        Condition("team_size", t, "team", "number of followers (the benchmark has 3)", (5, 8),
                  _key("n_agents", int), "", 3),
        Condition("leader_turns", t, "disturbance",
                  "a time-varying leader w_r(t) = 0.2 + a sin(0.1 t), amplitude a (rad/s; the expert "
                  "holds w_r(t_k)); lateral formation offsets", (0.03, 0.1, 0.2),
                  lambda a: {"leader": "time_varying", "w_amplitude": float(a)}, " rad/s"),
    ]


def _unreachable_graphs() -> tuple[dict[str, Any], ...]:
    """The paper's two graphs with follower 4 (1-based) cut off: no in-edges, not pinned, in both."""
    from .tasks.manipulator_consensus_paper import GRAPH_A, GRAPH_B

    out = []
    for g in (GRAPH_A, GRAPH_B):
        a, b = g.adjacency.copy(), g.pinning.copy()
        a[3] = 0.0
        b[3] = 0.0
        out.append({"A": a, "b": b})
    return tuple(out)


def _graph_sequence(kind: str) -> dict[str, Any]:
    from .tasks.manipulator_consensus_paper import GRAPH_A

    n = GRAPH_A.n
    empty = {"A": np.zeros((n, n)), "b": np.zeros(n)}
    graphs = {"cut_follower": _unreachable_graphs(),
              "blackout": ({"A": GRAPH_A.adjacency, "b": GRAPH_A.pinning}, empty)}[kind]
    return {"graphs": graphs, "require_spanning_tree": False, "switching_period": 1.0}


def _manipulator_consensus() -> list[Condition]:
    t = "manipulator_consensus"
    return [
        _mismatch(t, "mass", "link masses m1, m2"),
        _mismatch(t, "length", "link lengths l1, l2 (in the dynamics)", MISMATCH_SECONDARY),
        Condition("joint_noise", t, "sensor", "Gaussian noise on the arm's own joint angles q (rad) and "
                  "velocities q' (rad/s)", (0.001, 0.01, 0.05), _noise("q", "dq"), "", 0.0),
        Condition("torque_limit", t, "actuator", "the torque bound (N m; the benchmark's 2000, the "
                  "expert peaks near 940 in the first instants)", (500.0, 100.0, 30.0),
                  _key("torque_limit"), " N m", 2000.0),
        *_loss(t, "the follower -> follower edges of the graph in force"),
        Condition("graph_sequence", t, "network",
                  "switching graphs without the paper's connectivity, switching every 1 s: "
                  "cut_follower (follower 4 unreachable in both graphs), blackout (the paper's G_a, "
                  "then no edge and no pinning)", ("cut_follower", "blackout"), _graph_sequence),
    ]


def _delayed_sync() -> list[Condition]:
    t = "delayed_sync"
    return [
        _mismatch(t, "mass", "inertial parameters (masses and inertias of every link)"),
        _mismatch(t, "length", "link lengths (kinematics)", MISMATCH_SECONDARY),
        Condition("joint_noise", t, "sensor", "Gaussian noise (rad) on the joint angles q (the expert's "
                  "Jacobian and regressor)", (0.01, 0.05, 0.2), _noise("q"), " rad", 0.0),
        Condition("task_space_noise", t, "sensor", "Gaussian noise (m) on the measured end-effector "
                  "position x and tracking error e", (0.005, 0.02, 0.05), _noise("x", "e"), " m", 0.0),
        Condition("torque_limit", t, "actuator", "the torque bound (N m; the paper's 25)", (10.0, 5.0, 2.0),
                  _key("torque_limit"), " N m", 25.0),
        Condition("delay_scale", t, "network", "the ring's time-varying delays times the factor",
                  (2.0, 4.0, 8.0), _key("delay_scale"), "x", 1.0),
        *_loss(t, "the directed ring"),
        Condition("team_size", t, "team", "number of arms on the ring (the paper has 3)", (4, 5),
                  _key("n_agents", int), "", 3),
        Condition("start_noise", t, "initial", "uniform noise on the initial joint angles (deg; the "
                  "benchmark's 5)", (15.0, 30.0), _key("init_noise_deg"), " deg", 5.0),
    ]


def _dislodging() -> list[Condition]:
    t = "dislodging"
    return [
        _mismatch(t, "mass", "body and wheel masses"),
        _mismatch(t, "inertia", "inertias", MISMATCH_SECONDARY),
        _mismatch(t, "wheel_radius", "nominal wheel radius", MISMATCH_SECONDARY),
        Condition("speed_noise", t, "sensor",
                  "Gaussian noise on the measured speeds v (m/s) and omega (rad/s)",
                  (0.05, 0.2, 1.0), _noise("v", "omega"), "", 0.0),
        Condition("error_noise", t, "sensor",
                  "Gaussian noise on the measured tracking errors e_v (m), e_omega (rad) and the "
                  "transformed errors z", (0.01, 0.03, 0.1), _noise("e_v", "e_omega", "z"), "", 0.0),
        Condition("torque_limit", t, "actuator", "the per-wheel torque limit (N m; the benchmark's 1000)",
                  (500.0, 200.0, 100.0), _key("torque_limit"), " N m", 1000.0),
        *_loss(t, "the event-triggered channels (v, omega): a lost transmission leaves the actuator "
                  "its last command"),
        Condition("enemy_path", t, "disturbance", "off-paper enemy paths (line, fast_circle, weave)",
                  ("line", "fast_circle", "weave"), _key("enemy", str)),
    ]


@dataclasses.dataclass(frozen=True)
class Score:
    """How the stress benchmark scores an episode of ``task``: by its episode-summary ``metric``,
    whose label, unit and direction are the task's :class:`~mrenvs.core.metrics.Metric`
    declaration (``mrenvs.task_entry(task).metric(metric)``; nothing here repeats them), and
    when the episode counts as failed besides a terminated episode or a non-finite metric:
    worse than ``bound`` (in the metric's unit and direction) or any of the summary's ``flags``
    set. ``why`` says what the bound or the flags mean in the task's terms."""

    task: str
    metric: str
    bound: float | None = None
    flags: tuple[str, ...] = ()
    why: str = ""

    @property
    def declaration(self) -> Metric:
        """The task's declaration of :attr:`metric` (label, unit, direction)."""
        return task_entry(self.task).metric(self.metric)

    def failure(self, summary: dict[str, Any]) -> bool:
        """Whether a summary counts as failed by the flags or the bound (a missing value is not)."""
        if any(summary.get(flag) for flag in self.flags):
            return True
        value = summary.get(self.metric)
        if self.bound is None or value is None:
            return False
        good = value <= self.bound if self.declaration.lower_is_better else value >= self.bound
        return not good

    @property
    def description(self) -> str:
        """The score in words, from the metric's declaration: what it measures, its unit, which
        way is better, and when an episode failed."""
        m = self.declaration
        reasons = []
        if self.bound is not None:
            worse = "above" if m.lower_is_better else "below"
            reasons.append(f"`{self.metric}` {worse} {self.bound:g} {m.unit}")
        if self.flags:
            reasons.append(" or ".join(f"`{flag}`" for flag in self.flags) + " set in the summary")
        failed = " or ".join(reasons) if reasons else "terminated early or non-finite only"
        return (f"{m.label} ({m.unit}, {m.direction} is better); failed: {failed}"
                + (f" ({self.why})" if self.why else ""))


#: the score of each task that states one (docs/STRESS.md, "Scores"); any other task is scored
#: by :func:`score`'s default
SCORES: dict[str, Score] = {
    "target_enclosing": Score("target_enclosing", "radius_error_max", bound=1.0,
                              why="half the circle's radius"),
    "leader_following": Score("leader_following", "formation_error_max", bound=0.1,
                              why="the expert's transients from the random starts graze a neighbour, so "
                                  "collisions are not failures"),
    "manipulator_consensus": Score("manipulator_consensus", "error_at_T",
                                   flags=("funnel_violations", "blow_up"),
                                   why="the funnel violated or the state blown up"),
    "delayed_sync": Score("delayed_sync", "rms_tracking_error", bound=0.1, flags=("failed",),
                          why="a task failure: singular, too fast, non-finite; the bound is the circle's "
                              "radius"),
    "dislodging": Score("dislodging", "rms_z_v", flags=("failure",),
                        why="the task's failure: the enemy lost from the hard band"),
}


def score(task: str) -> Score:
    """The stress score of ``task``: its entry in :data:`SCORES`, else its first main metric
    (``TaskEntry.main_metrics[0]``) with no failure but a terminated episode or a non-finite value."""
    _check_known(task)
    if task in SCORES:
        return SCORES[task]
    entry = task_entry(task)
    if not entry.main_metrics:
        raise ValueError(f"task {task!r} has no main metrics (TaskEntry.main_metrics) to score the stress "
                         "suite by")
    return Score(task, entry.main_metrics[0])


#: the stress suite's episodes where they differ from the benchmark's: the metrics above are
#: settled well before the benchmark's horizon, and the 1 ms tasks dominate the run time
EPISODES: dict[str, dict[str, Any]] = {
    "manipulator_consensus": {"episode_time": 2.0},
    "delayed_sync": {"episode_time": 4.0, "metric_window": 2.0},
    "dislodging": {"episode_time": 30.0},
}

#: the tasks that list their own conditions (any other gets :func:`derived_conditions`)
OWN_CONDITIONS: dict[str, Callable[[], list[Condition]]] = {
    "target_enclosing": _target_enclosing, "leader_following": _leader_following,
    "manipulator_consensus": _manipulator_consensus, "delayed_sync": _delayed_sync,
    "dislodging": _dislodging,
}


def _check_known(task: str) -> None:
    if task not in catalog.TASKS:
        raise ValueError(f"unknown task {task!r}; tasks are {', '.join(catalog.TASKS)}")


#: the severities of the derived sensing conditions (unitless: a probability, env steps)
DROPOUT = (0.1, 0.3, 0.6)
DELAY_STEPS = (1, 3, 10)
JITTER_STEPS = (2, 5, 10)


def _obs_channel(effect: str, cast: Callable[[Any], Any]) -> Callable[[Any], dict[str, Any]]:
    return lambda v: {"obs_channel": {effect: cast(v)}}


def _plant_parameters(task_cls: type) -> tuple[str, ...]:
    """The ``PLANT_PARAMETERS`` a task declares beside its task class or its configuration (or
    beside a class they derive from: a later version's subclasses live in its versioned module)."""
    for cls in (*task_cls.__mro__, *task_cls.Config.__mro__):
        declared = getattr(sys.modules.get(cls.__module__), "PLANT_PARAMETERS", None)
        if declared:
            return tuple(declared)
    return ()


def derived_conditions(task: str) -> list[Condition]:
    """The conditions of a task that lists none of its own, from what it declares.

    Every task: lost sensor readings (``obs_channel["dropout"]``, probability), a constant
    sensing delay (``"delay"``, env steps) and a random one (``"delay_jitter"``, up to that many
    env steps), on every field of its ``obs_layout``. A task whose configuration has
    ``plant_scale`` and which declares ``PLANT_PARAMETERS``: each parameter's mismatch. A task
    that declares messages (:meth:`~mrenvs.core.task.Task.message_channel`): message loss and
    loss bursts. A configuration with ``n_agents``: half and twice the benchmark's team (the
    sizes its configuration accepts).
    """
    entry = task_entry(task)
    task_cls, nominal = entry.task, entry.benchmark_config
    fields = {f.name for f in dataclasses.fields(task_cls.Config)}
    out = [
        Condition("obs_dropout", task, "sensor", "every observation lost with probability p (the agent "
                  "keeps the last one that arrived)", DROPOUT, _obs_channel("dropout", float), "", 0.0),
        Condition("obs_delay", task, "sensor", "every observation that many env steps old",
                  DELAY_STEPS, _obs_channel("delay", int), " steps", 0),
        Condition("obs_delay_jitter", task, "sensor", "every observation a random 0 to that many env steps "
                  "old, drawn at every step", JITTER_STEPS, _obs_channel("delay_jitter", int), " steps", 0),
    ]
    if "plant_scale" in fields:
        out += [_mismatch(task, p, p.replace("_", " ")) for p in _plant_parameters(task_cls)]
    probe = task_cls(task_cls.Config.from_kwargs(**nominal), 1)
    if probe.messages is not None:
        out += _loss(task, "the edges the task declares")
    if "n_agents" in fields:
        n = int(nominal.get("n_agents", task_cls.Config().n_agents))
        sizes = []
        for size in dict.fromkeys((n // 2, 2 * n)):
            try:
                task_cls.Config.from_kwargs(**{**nominal, "n_agents": size})
            except ConfigError:
                continue
            if size != n:
                sizes.append(size)
        if sizes:
            out.append(Condition("team_size", task, "team", f"number of agents (the benchmark has {n})",
                                 tuple(sizes), _key("n_agents", int), "", n))
    return out


def conditions(task: str) -> list[Condition]:
    """The stress conditions of ``task``, in table order (by family): its own list where
    :data:`OWN_CONDITIONS` has one, else :func:`derived_conditions`."""
    _check_known(task)
    out = OWN_CONDITIONS[task]() if task in OWN_CONDITIONS else derived_conditions(task)
    return sorted(out, key=lambda c: FAMILIES.index(c.family))


def condition(task: str, name: str) -> Condition:
    """The condition ``name`` of ``task``; ``ValueError`` naming the known ones otherwise."""
    found = {c.name: c for c in conditions(task)}
    if name not in found:
        raise ValueError(f"{task} has no stress condition {name!r}; it has {', '.join(found)}")
    return found[name]


def config(task: str, name: str, severity: Any) -> dict[str, Any]:
    """The full env keywords of condition ``name`` at ``severity``: the task's benchmark
    configuration and stress episodes (:data:`EPISODES`) updated with the condition's keys."""
    return {**nominal_config(task), **condition(task, name).config(severity)}


def nominal_config(task: str) -> dict[str, Any]:
    """The env keywords of the unstressed runs: the benchmark configuration and :data:`EPISODES`."""
    _check_known(task)
    return {**task_entry(task).benchmark_config, **EPISODES.get(task, {})}


def make_env(task: str, name: str, severity: Any, **kwargs: Any) -> Any:
    """The PettingZoo parallel env of ``task`` under condition ``name`` at ``severity``
    (``kwargs`` override it, e.g. ``max_cycles``)."""
    return task_module(task).parallel_env(**{**config(task, name, severity), **kwargs})


__all__ = ["EPISODES", "FAMILIES", "MISMATCH", "MISMATCH_SECONDARY", "OWN_CONDITIONS", "SCORES", "VERSION",
           "Condition", "Score", "condition", "conditions", "config", "derived_conditions", "make_env",
           "nominal_config", "score"]

"""The task interface: a handful of documented hooks over batched arrays.

A task is one small module that subclasses :class:`Task`. Every array leads with
``(num_envs, n_agents)`` (or ``(num_envs,)`` for per-env quantities); nothing in
the step path loops over envs or agents in Python. The simulator
(:class:`mrenvs.core.sim.BatchedSim`) calls the hooks in this order::

    reset(env_ids, rngs)                        # on reset, for a subset of envs
    apply_action(action)                        # physical, clipped; once per env step
    repeat config.action_repeat times:          # the control periods of one env step
        before_period()                         # inner controller: sample, quantize, hold
        x <- RK4(derivative, x, dt, substeps)   # input held over the period
        t <- (periods done) * dt
        after_period()                          # per-period buffers, filters, statistics
    post_step()                                 # per-step buffers, triggers, statistics
    reward(), terminated(), observe(), metrics()

and, on demand, ``summary(env_id)``, ``global_state()`` and ``draw(ax, env_id)``.

Sensing and communication belong to the simulator too (:mod:`mrenvs.core.channels`): the
observation channel works on ``obs_layout`` after :meth:`Task.observe`, with no task code; a
task that exchanges messages declares them once (:meth:`Task.message_channel`: its edges, the
width of a message, the agent each edge reaches) and sends and reads through the channel it
gets; the counts of lost messages join its metrics and summaries by themselves.

Time belongs to the simulator: ``self.dt`` is the control period (``config.dt``),
``self.step_dt`` one env step (``dt * config.action_repeat``) and ``self.t`` the time of
every env, which the simulator sets; a task never redefines them or runs its own
integrator loop. A task whose input is tabulated on the RK4 half-step grid sets
``staged = True`` and receives ``stage=k`` in :meth:`Task.derivative`.

The horizon is defined here too, once: ``self.horizon_steps`` (env steps,
:meth:`Task.horizon_steps_for`) and ``self.horizon`` (seconds). The simulator truncates at
it, the faces and the Gymnasium registration report it, and a task's windows, buffers and
failure cost read it; a task whose default episode length depends on its configuration
overrides :meth:`Task.default_episode_time_for`.

The contract is checked when a task is built: a class that lacks one of the class
attributes of :data:`REQUIRED_CLASS_ATTRIBUTES`, or whose ``__init__`` leaves out one of
:data:`REQUIRED_ATTRIBUTES`, raises :class:`TaskContractError` naming what is missing.
"""

from __future__ import annotations

import functools
from abc import ABCMeta, abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from .channels import MessageChannel
from .columns import Columns, summaries_from_columns
from .config import TaskConfig
from .integrator import State, integrate
from .layout import Layout

#: the class attributes every task sets (:class:`Task`'s docstring says what each is)
REQUIRED_CLASS_ATTRIBUTES = ("name", "Config", "default_episode_time")
#: the instance attributes every task's ``__init__`` sets
REQUIRED_ATTRIBUTES = ("agents", "obs_low", "obs_high", "act_low", "act_high", "state_low",
                       "state_high", "params", "obs_layout", "x")


class TaskContractError(TypeError):
    """A task class or instance lacks an attribute the :class:`Task` contract requires (the
    message names each one)."""


class _TaskMeta(ABCMeta):
    """Checks the contract once a task is built: the class attributes, then what ``__init__``
    set (a subclass's ``__init__`` sets its attributes after ``Task.__init__`` ran, so only the
    finished instance can be checked)."""

    def __call__(cls, *args: Any, **kwargs: Any) -> Any:
        missing = [a for a in REQUIRED_CLASS_ATTRIBUTES if not hasattr(cls, a)]
        if missing:
            raise TaskContractError(f"task class {cls.__qualname__} must set the class attribute(s) "
                                    f"{', '.join(missing)}")
        task = super().__call__(*args, **kwargs)
        missing = [a for a in REQUIRED_ATTRIBUTES if not hasattr(task, a)]
        if missing:
            raise TaskContractError(f"task {cls.__qualname__}: __init__ must set {', '.join(missing)} "
                                    f"(the attributes every task sets, see mrenvs.core.task.Task)")
        return task


class Task(metaclass=_TaskMeta):
    """Base class of a batched multi-robot task.

    Class attributes a task sets: ``name`` (e.g. ``"target_enclosing"``),
    ``version`` (the ``_vN`` suffix), ``Config`` (its frozen config dataclass),
    ``default_episode_time`` (seconds) and ``render_fps``.

    Instance attributes a task sets in ``__init__``: ``agents`` (names),
    ``obs_low``/``obs_high`` (per agent, float32), ``act_low``/``act_high``
    (physical action bounds per agent; the faces expose a ``[-1, 1]`` Box mapped
    affinely onto them), ``state_low``/``state_high`` (finite bounds of
    :meth:`global_state`; observations and states are saturated into their bounds),
    ``params`` (the public parameters an expert may read), ``obs_layout`` (the named
    columns of the observation, :class:`~mrenvs.core.layout.Layout`; the task writes its
    observation and experts read it by these names) and ``x`` (the state dict integrated
    by RK4).
    """

    name: ClassVar[str]
    version: ClassVar[int] = 0
    Config: ClassVar[type[TaskConfig]]
    default_episode_time: ClassVar[float]
    render_fps: ClassVar[int] = 20
    # Gymnasium ids, test configurations and benchmark settings are not simulation: they
    # live in the task's registry entry (``ENTRY`` in its versioned module, see
    # :mod:`mrenvs.core.registry`).

    agents: list[str]
    obs_low: np.ndarray
    obs_high: np.ndarray
    act_low: np.ndarray
    act_high: np.ndarray
    state_low: np.ndarray
    state_high: np.ndarray
    params: Any
    obs_layout: Layout
    x: State

    #: ``derivative`` takes ``stage=k``, the RK4 half-step grid index (see integrator)
    staged: ClassVar[bool] = False
    #: the message channel a task declares (:meth:`message_channel`); ``None``: no messages
    messages: MessageChannel | None = None
    #: ``{state field: largest physical magnitude}``: a control period whose result is
    #: non-finite or beyond it is not taken, and ``left_envelope`` is set
    #: (:mod:`mrenvs.core.envelope`); empty: no check
    state_envelope: ClassVar[Mapping[str, float]] = {}
    #: :meth:`metrics` returns new float64 arrays on every call (none of the task's buffers),
    #: so the faces keep them in the infos without a copy
    fresh_metrics: ClassVar[bool] = False

    def __init__(self, config: TaskConfig, num_envs: int) -> None:
        self.config = config
        self.num_envs = num_envs
        self.dt = float(config.dt)  # the control period
        self.step_dt = float(config.dt) * int(config.action_repeat)  # one env step
        #: the episode length in env steps, the one the simulator truncates at
        self.horizon_steps = self.horizon_steps_for(config)
        self.t = np.zeros(num_envs)
        #: ``(E,)``: the envs whose state would have left ``state_envelope`` this episode
        #: (set by the simulator, cleared at their reset)
        self.left_envelope = np.zeros(num_envs, dtype=bool)

    @classmethod
    def default_episode_time_for(cls, config: TaskConfig) -> float:
        """The episode length (s) where ``config.episode_time`` is None: by default the class's
        ``default_episode_time``; a task whose default depends on its configuration overrides this."""
        return cls.default_episode_time

    @classmethod
    def horizon_steps_for(cls, config: TaskConfig) -> int:
        """The horizon of ``config`` in env steps: ``max_cycles``, else ``episode_time`` (or
        :meth:`default_episode_time_for`) over ``step_dt``, rounded, at least 1 (the same
        number an instance's ``horizon_steps`` holds, without building the task)."""
        return config.horizon_steps(cls.default_episode_time_for(config))

    @property
    def horizon(self) -> float:
        """The episode length in seconds, ``horizon_steps * step_dt``."""
        return self.horizon_steps * self.step_dt

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    def message_channel(self, edges: tuple[int, ...], width: int | None = None,
                        receivers: np.ndarray | None = None, values: bool = True) -> MessageChannel:
        """Declare the task's messages and get their channel (also kept as ``self.messages``).

        ``edges``: the shape of the edge mask (``(N,)``: one edge per receiver; ``(N, N)``:
        receiver ``i``, sender ``j``); ``width``: the columns of one message (``None``: a
        number); ``receivers``: the agent each edge of the flattened mask reaches (``None``:
        every agent reads the env's total); ``values=False``: the channel carries arrival
        instants only (the task holds what arrives). The task resets it with the messages of the
        reset instant (:meth:`MessageChannel.reset`), sends at its transmission slots
        (:meth:`MessageChannel.send`) and reads what arrived (:meth:`MessageChannel.receive`);
        the configuration (``message_loss``, ``message_channel``) decides the rest.
        """
        self.messages = MessageChannel(self.config, self.num_envs, edges, width,
                                       len(self.agents), receivers, values)
        return self.messages

    def _message_metrics(self, out: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        channel = self.messages
        if channel is not None and channel.counts:
            out["messages_lost"] = channel.lost_by_agent()
        return out

    def _message_summary(self, out: Any, env_ids: Any) -> Any:
        channel = self.messages
        if channel is not None and channel.counts and out is not None:
            out.update(channel.summary_counts(env_ids))
        return out

    # ---- hooks ---------------------------------------------------------------
    @abstractmethod
    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Initialise the rows ``env_ids`` of every state array (and ``t``)."""

    def apply_action(self, action: np.ndarray) -> None:
        """Receive the physical, clipped action ``(E, N, act_dim)`` for this period.

        The default holds it as ``self.u``; tasks with a network (sampling,
        quantizers, event triggers) transform it here.
        """
        self.u = action

    def before_period(self) -> None:
        """Start one control period (``self.t`` is its start): the inner controller's
        sampling, quantization or hold. Called ``action_repeat`` times per env step."""

    @abstractmethod
    def derivative(self, t: np.ndarray, x: State) -> State:
        """Right-hand side of the closed plant, used by RK4 with the period's input held."""

    def integrate_period(self, x: State, substeps: int, staged: bool) -> State:
        """The state at the end of the control period that starts at ``self.t`` in state ``x``:
        ``substeps`` RK4 steps of :meth:`derivative` (:func:`~mrenvs.core.integrator.integrate`).
        A task may supply a compiled form of the same steps."""
        return integrate(self.derivative, self.t, x, self.dt, substeps, staged)

    def after_period(self) -> None:
        """End one control period (``self.t`` already advanced): per-period buffers,
        filters and statistics. Called ``action_repeat`` times per env step."""

    def post_step(self) -> None:
        """Update buffers and accumulators after the env step (``t`` already advanced)."""

    @abstractmethod
    def observe(self) -> np.ndarray:
        """Per-agent observations ``(E, N, obs_dim)``.

        Reads the state and changes nothing: the simulator may call it after
        :meth:`reward` and after resetting some rows (a vector env's autoreset), once.
        """

    def saturated_observation(self, low: np.ndarray, high: np.ndarray) -> np.ndarray | None:
        """:meth:`observe` as float32, saturated into ``[low, high]`` (float32, per
        observation entry), C-contiguous: what the simulator makes of it when no observation
        channel is configured (:meth:`BatchedSim.observe <mrenvs.core.sim.BatchedSim.observe>`),
        the same bits, in one pass; ``None`` (the default): the simulator forms it. A hook for
        a compiled step."""
        return None

    @abstractmethod
    def reward(self) -> np.ndarray:
        """Per-agent rewards ``(E, N)`` for the step just taken."""

    @abstractmethod
    def metrics(self) -> dict[str, np.ndarray]:
        """Per-step metrics, each ``(E, N)``, reported as flat ``infos[agent][name]`` floats by
        every face (:mod:`mrenvs.faces.infos`)."""

    def terminated(self) -> np.ndarray:
        """Per-agent terminal failures ``(E, N)``; by default the state turned non-finite or
        would have left ``state_envelope``."""
        finite = ~self.left_envelope
        for value in self.x.values():
            ok = np.isfinite(value)
            if not ok.all():  # the common case needs no per-env reduction
                finite &= ok.reshape(self.num_envs, -1).all(axis=1)
        return np.repeat(~finite[:, None], self.n_agents, axis=1)

    def cost(self) -> np.ndarray | None:
        """Per-agent constraint cost ``(E, N)`` (Safety-Gymnasium style), or ``None``."""
        return None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.summary is Task.summary and cls.summaries is Task.summaries \
                and cls.summary_columns is Task.summary_columns:
            raise TaskContractError(f"{cls.__name__} must define summary(env_id), summaries(env_ids) "
                                    "or summary_columns(env_ids)")
        _report_messages(cls)

    def summary(self, env_id: int) -> dict[str, Any]:
        """The episode summary of one env (reported at the last step).

        A task defines this, :meth:`summaries` or :meth:`summary_columns` (the others
        follow); with
        :class:`~mrenvs.core.stats.EpisodeStats`, ``self.stats.summaries(env_ids)`` plus the
        task's derived entries is usually all of it.
        """
        return self.summaries(np.array([env_id]))[0]

    def summaries(self, env_ids: np.ndarray) -> list[dict[str, Any]]:
        """The summaries of several envs that finished on the same step.

        The default converts :meth:`summary_columns` where the task gives them, else asks
        :meth:`summary` once per env.
        """
        columns = self.summary_columns(np.asarray(env_ids))
        if columns is not None:
            return summaries_from_columns(columns, len(env_ids))
        return [self.summary(int(i)) for i in env_ids]

    def summary_columns(self, env_ids: np.ndarray) -> Columns | None:
        """The summaries of ``env_ids`` as one table of columns (:mod:`mrenvs.core.columns`),
        or ``None`` for a task that gives per-env dicts.

        A task whose episodes end at different steps in a large batch defines this: the
        vector faces then merge the table into their infos a column at a time, and the
        per-env dicts of the other faces are converted from the same table.
        """
        return None

    @abstractmethod
    def global_state(self) -> np.ndarray:
        """Global state ``(E, state_dim)`` for centralised critics (``state()``)."""

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        """Draw env ``env_id`` on a matplotlib axes (for ``rgb_array`` frames)."""
        raise NotImplementedError

    #: Perturbations :meth:`perturb` supports (the interactive viewer offers these).
    perturbations: ClassVar[tuple[str, ...]] = ()

    def perturb(self, kind: str, env_id: int, rng: np.random.Generator) -> str:
        """Perturb env ``env_id`` (``"push"`` a robot, add a ``"disturbance"``, ``"cut_link"``).

        Returns a one-line description of what was done; unsupported kinds raise
        ``NotImplementedError``.
        """
        raise NotImplementedError(f"{self.name} does not support the perturbation {kind!r}")

    def positions(self) -> np.ndarray | None:
        """Planar positions ``(E, K, 2)`` recorded as trails for drawing, or ``None``."""
        return None


def _report_messages(cls: type[Task]) -> None:
    """Make the message channel's counts part of what ``cls``'s own ``metrics``, ``summary``,
    ``summaries`` and ``summary_columns`` return (``messages_lost`` per step; ``messages_sent``
    and ``messages_lost`` per episode), so that no task reports them by hand. Nothing changes
    where the channel drops nothing: the paper's metrics and summaries keep their keys."""
    own = cls.__dict__

    def wrap(name: str, add: Any) -> None:
        inner = own[name]
        if getattr(inner, "_reports_messages", False):
            return

        @functools.wraps(inner)
        def reported(self: Task, *args: Any) -> Any:
            return add(self, inner(self, *args), *args)

        reported._reports_messages = True  # type: ignore[attr-defined]
        setattr(cls, name, reported)

    if "metrics" in own:
        wrap("metrics", lambda self, out: self._message_metrics(out))
    if "summary" in own:
        wrap("summary", lambda self, out, env_id: self._message_summary(out, env_id))
    if "summary_columns" in own:
        wrap("summary_columns", lambda self, out, env_ids: self._message_summary(out, np.asarray(env_ids)))
    if "summaries" in own:
        def each(self: Task, out: list[dict[str, Any]], env_ids: Any) -> list[dict[str, Any]]:
            for summary, e in zip(out, np.asarray(env_ids).tolist()):
                self._message_summary(summary, e)
            return out

        wrap("summaries", each)

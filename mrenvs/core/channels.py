"""Channels: what sensing does to a task's observation and what the network does to its messages.

The simulator owns both channels, for every task alike:

- the **observation channel** sits between a task's :meth:`~mrenvs.core.task.Task.observe` and
  the policy. It works on the task's published ``obs_layout`` (fields by name), so every
  effect reaches every task without a line of task code;
- the **message channel** sits on the edges a task declares (:meth:`Task.message_channel
  <mrenvs.core.task.Task.message_channel>`: how many edges, how wide a message, which agent
  receives each edge). The task sends at its transmission instants and reads what the
  receivers hold; the channel decides what arrives (loss), when (delay), and keeps the last
  message that arrived (hold-last). The simulator adds its counts to the task's metrics
  (``messages_lost``) and episode summaries (``messages_sent``, ``messages_lost``).

Configuration, common to every task's configuration (:class:`~mrenvs.core.config.TaskConfig`):
``obs_channel`` and ``message_channel`` map an effect's name to its setting, e.g.
``obs_channel={"noise": {"q": 0.01}, "delay": 2}``; ``obs_noise`` and ``message_loss`` are the
short forms of their ``"noise"`` and ``"loss"`` entries. ``None`` (every default) is the
paper's sensing and network: nothing is drawn and every trajectory is the nominal one, bit for
bit.

An effect is one class, one module under :mod:`mrenvs.network.effects`: it subclasses
:class:`ObservationEffect` or :class:`MessageEffect` with a ``key`` (its name in the mapping)
and an ``order`` (its place in the channel), and is then known to every task. Effects run in
ascending ``order``; each sees the output of the ones before it.

Randomness: an effect that draws spawns, at every reset of an env, one generator from that
env's seeded generator (``Generator.spawn``), in the order of the channel (the message
channel's effects at the point where the task resets its messages, then the observation
channel's after the task's reset). The draws are fixed by the seed, leave the env's own
stream (its initial state) untouched, and row ``i`` of a batch gets what the single env
seeded ``seed + i`` gets.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from .config import SHARED_CHECKS, ConfigError, plain
from .layout import Layout

#: effect classes by channel ("observation", "message") and key, filled as effect modules load
_EFFECTS: dict[str, dict[str, type[Effect]]] = {"observation": {}, "message": {}}
#: the short configuration keys, each one entry of a channel's mapping
SHORT_KEYS = {"obs_noise": ("obs_channel", "noise"), "message_loss": ("message_channel", "loss")}
CHANNEL_KEYS = {"observation": "obs_channel", "message": "message_channel"}


def spawn(rng: np.random.Generator) -> np.random.Generator:
    """A generator fixed by ``rng``'s seed that does not advance ``rng``'s own stream."""
    return rng.spawn(1)[0]


class Effect:
    """One effect of a channel (see the module docs). Subclasses set ``key`` and ``order``."""

    channel: ClassVar[str]
    key: ClassVar[str]
    order: ClassVar[int]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "key" in cls.__dict__:  # a concrete effect: known to every task from now on
            known = _EFFECTS[cls.channel]
            if cls.key in known and known[cls.key].__qualname__ != cls.__qualname__:
                raise TypeError(f"two {cls.channel} effects named {cls.key!r}: "
                                f"{known[cls.key].__qualname__} and {cls.__qualname__}")
            known[cls.key] = cls

    @classmethod
    def parse(cls, value: Any, name: str) -> Any:
        """The effect's setting from its configuration value, or ``None`` for "off"; raises
        :class:`ConfigError` naming ``name`` (the configuration key and entry) otherwise."""
        raise NotImplementedError

    #: an effect whose setting changes nothing (every std 0) sets this False: it is left out
    active: bool = True

    def __init__(self) -> None:
        self._rngs: list[np.random.Generator | None] = []

    def _spawn(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator], num_envs: int) -> None:
        if len(self._rngs) != num_envs:
            self._rngs = [None] * num_envs
        for k, e in enumerate(np.asarray(env_ids, dtype=np.int64).tolist()):
            self._rngs[e] = spawn(rngs[k])


class ObservationEffect(Effect):
    """An effect on the observation ``(E, N, width)`` laid out by the task's ``obs_layout``.

    Protocol (the :class:`ObservationChannel` calls it): :meth:`reset` the rows of a reset,
    :meth:`step` after every env step (the new instant), :meth:`output` whenever the
    observation is read (the same instant: nothing advances). ``x`` is the effect's input at
    the instant: the task's observation after the effects before it. An effect with
    ``needs_input = False`` reads ``x`` only in :meth:`output` (it may be ``None`` elsewhere).
    """

    channel = "observation"
    #: whether :meth:`reset` and :meth:`step` need the input of the instant (a history)
    needs_input: ClassVar[bool] = False

    def __init__(self, setting: Any, layout: Layout, num_envs: int, n_agents: int, name: str) -> None:
        super().__init__()
        self.setting, self.layout, self.num_envs, self.n_agents, self.name = \
            setting, layout, num_envs, n_agents, name

    def columns(self, per_field: Mapping[str, Any], what: str) -> np.ndarray:
        """A ``(width,)`` vector from ``{field: value}`` (one value for a field or one per
        column; the other columns 0), checked against the layout and naming the key."""
        layout, out = self.layout, np.zeros(self.layout.width)
        for field, value in per_field.items():
            if field not in layout:
                raise ConfigError(f"{self.name}: unknown observation field {field!r}; the fields are "
                                  f"{list(layout.names)}")
            value = np.asarray(plain(value), dtype=float)
            if value.ndim and value.shape != (layout.width_of(field),):
                raise ConfigError(f"{self.name}[{field!r}]: one {what} for the field or "
                                  f"{layout.width_of(field)} (one per column), got {value.shape[0]}")
            out[layout.slice(field)] = value
        return out

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator], x: np.ndarray | None) -> None:
        """Restart the rows ``env_ids`` at their first instant (``x``: the input of every row)."""

    def step(self, x: np.ndarray | None) -> None:
        """Advance every env to the instant just reached (``x``: its input)."""

    def output(self, x: np.ndarray) -> np.ndarray:
        """The effect's output at the current instant (a new array, or ``x`` itself)."""
        return x


class MessageEffect(Effect):
    """An effect on the messages of a task's edges, one transmission slot at a time.

    :meth:`slot` receives the messages ``value`` (broadcast to the held shape ``(E, *held)``, or
    ``None`` on a channel that carries only arrival instants) and the edges that deliver them
    ``arrived`` ``(E, n_edges)``; it returns the pair that continues down the channel.
    """

    channel = "message"
    #: whether the effect needs the messages' values (refused on a channel that carries none)
    needs_values: ClassVar[bool] = False
    #: whether the effect drops messages (the channel counts them as lost)
    drops: ClassVar[bool] = False

    def __init__(self, setting: Any, num_envs: int, held: tuple[int, ...], n_edges: int, name: str) -> None:
        super().__init__()
        self.setting, self.num_envs, self.held, self.n_edges, self.name = \
            setting, num_envs, held, n_edges, name

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator],
              value: np.ndarray | None) -> None:
        """Restart the rows ``env_ids`` (``value``: what the receivers hold after the reset)."""

    def slot(self, value: np.ndarray | None, arrived: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
        return value, arrived


def effect_classes(channel: str) -> dict[str, type[Effect]]:
    """The effects known to ``channel`` ("observation" or "message"), by key."""
    return dict(_EFFECTS[channel])


def channel_settings(config: Any, channel: str) -> dict[str, Any]:
    """``{effect key: parsed setting}`` of the active effects of one channel of ``config``
    (its ``obs_channel``/``message_channel`` mapping with the short keys merged in), in the
    channel's order; raises :class:`ConfigError` naming the key on a bad value."""
    key = CHANNEL_KEYS[channel]
    raw = plain(getattr(config, key, None))
    if raw is None:
        entries: dict[str, tuple[str, Any]] = {}
    elif isinstance(raw, Mapping) and all(isinstance(k, str) for k in raw):
        entries = {k: (f"{key}[{k!r}]", v) for k, v in raw.items()}
    else:
        raise ConfigError(f"{key} must be None or a mapping from effect names to settings "
                          f"(effects: {sorted(_EFFECTS[channel])}), got {raw!r}")
    for short, (target, entry) in SHORT_KEYS.items():
        value = getattr(config, short, None)
        if target == key and value is not None:
            if entry in entries:
                raise ConfigError(f"{short} and {key}[{entry!r}] set the same effect; give one of them")
            entries[entry] = (short, value)
    known = _EFFECTS[channel]
    unknown = sorted(set(entries) - set(known))
    if unknown:
        raise ConfigError(f"{key}: unknown effect(s) {unknown}; the {channel} effects are {sorted(known)}")
    settings = {}
    for name in sorted(entries, key=lambda k: (known[k].order, k)):
        label, value = entries[name]
        setting = known[name].parse(value, label)
        if setting is not None:
            settings[name] = (label, setting)
    return settings


def check_channels(config: Any) -> None:
    """Raise :class:`ConfigError` naming the key unless both channels' settings of ``config``
    parse (the layout-dependent checks follow when the simulator builds the channels)."""
    channel_settings(config, "observation")
    channel_settings(config, "message")


SHARED_CHECKS.append(check_channels)


class ObservationChannel:
    """The observation channel of one simulator: the active effects, in order (module docs).

    Inactive (no effect configured): :meth:`apply` returns the observation itself and
    nothing else does anything.
    """

    def __init__(self, config: Any, layout: Layout | None, num_envs: int, n_agents: int) -> None:
        known = _EFFECTS["observation"]
        settings = channel_settings(config, "observation")
        if settings and layout is None:
            raise ConfigError(f"{next(iter(settings.values()))[0]}: the task publishes no obs_layout, "
                              f"so no observation effect can name its fields")
        built = [known[key](setting, layout, num_envs, n_agents, label)
                 for key, (label, setting) in settings.items()]
        self.effects: list[ObservationEffect] = [e for e in built if e.active]
        self.active = bool(self.effects)
        self.needs_input = any(e.needs_input for e in self.effects)

    def _pass(self, x: np.ndarray | None, act: Callable[[ObservationEffect, Any], None]) -> None:
        for effect in self.effects:
            act(effect, x)
            if x is not None:
                x = effect.output(x)

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator],
              observe: Callable[[], np.ndarray]) -> None:
        """Restart the rows ``env_ids`` (after the task's reset; ``observe`` is the task's)."""
        if self.active:
            x = observe() if self.needs_input else None
            self._pass(x, lambda effect, x: effect.reset(env_ids, rngs, x))

    def step(self, observe: Callable[[], np.ndarray]) -> None:
        """Advance to the instant an env step reached (after the task's ``post_step``)."""
        if self.active:
            self._pass(observe() if self.needs_input else None, lambda effect, x: effect.step(x))

    def apply(self, obs: np.ndarray) -> np.ndarray:
        """The observation of the current instant through every effect."""
        for effect in self.effects:
            obs = effect.output(obs)
        return obs


class MessageChannel:
    """The messages on a task's edges (module docs): ``value`` ``(E, *edges[, width])`` is what the
    receivers hold; :attr:`sent` and :attr:`lost` count, per ``(env, edge)``, the transmissions
    since the reset and the ones a dropping effect lost.

    ``edges`` is the shape of the edge mask (``(N,)``: one edge per receiver; ``(N, N)``:
    receiver ``i``, sender ``j``); ``width`` the columns of one message (``None``: a number).
    ``receivers[k]`` is the agent that receives edge ``k`` of the flattened mask (``None``: every
    agent reads the env's total, in the metrics). ``values=False`` declares a channel that
    carries only arrival instants (the task holds what arrives itself).
    """

    def __init__(self, config: Any, num_envs: int, edges: tuple[int, ...], width: int | None,
                 n_agents: int, receivers: np.ndarray | None, values: bool = True) -> None:
        known = _EFFECTS["message"]
        self.edges, self.n_agents = tuple(int(k) for k in edges), n_agents
        self.width = None if width is None else int(width)
        self.n_edges = int(np.prod(self.edges))
        self.receivers = None if receivers is None else np.asarray(receivers, dtype=np.int64)
        if self.receivers is not None and self.receivers.shape != (self.n_edges,):
            raise ValueError(f"receivers: one agent per edge ({self.n_edges}), got {self.receivers.shape}")
        self.shape = (num_envs,) + self.edges + (() if width is None else (self.width,))
        self.effects: list[MessageEffect] = []
        for key, (label, setting) in channel_settings(config, "message").items():
            if known[key].needs_values and not values:
                raise ConfigError(f"{label}: this task's messages are arrival instants whose contents "
                                  f"it holds itself; {key!r} needs messages sent by value")
            self.effects.append(known[key](setting, num_envs, self.shape[1:], self.n_edges, label))
        self.active = bool(self.effects)
        self.counts = self.active and any(e.drops for e in self.effects)
        self.sent = np.zeros((num_envs, self.n_edges), dtype=np.int64)
        self.lost = np.zeros((num_envs, self.n_edges), dtype=np.int64)
        self.values = values
        self.value = np.zeros(self.shape) if values and self.active else None

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator], value: Any = None) -> None:
        """Restart the rows ``env_ids``: every message of the reset instant arrives (``value``,
        broadcast to the held shape of those rows)."""
        if not self.active:
            return
        env_ids = np.asarray(env_ids, dtype=np.int64)
        self.sent[env_ids] = 0
        self.lost[env_ids] = 0
        if self.value is not None:
            self.value[env_ids] = value
            value = self.value[env_ids]
        for effect in self.effects:  # (the order in which the effects spawn their generators)
            effect.reset(env_ids, rngs, value)

    def _slot(self, value: np.ndarray | None, sending: np.ndarray | None) -> np.ndarray:
        e = len(self.sent)
        arrived = np.ones((e, self.n_edges), dtype=bool) if sending is None else \
            np.asarray(sending, dtype=bool).reshape(e, -1)
        sent = arrived
        for effect in self.effects:
            kept = arrived
            value, arrived = effect.slot(value, arrived)
            if effect.drops:
                self.lost += kept & ~arrived
        self.sent += sent
        if value is not None:
            mask = arrived.reshape((e,) + self.edges + (() if self.width is None else (1,)))
            np.copyto(self.value, value, where=mask)
        return arrived

    def send(self, value: np.ndarray, sending: np.ndarray | None = None) -> np.ndarray:
        """One transmission slot: the edges in ``sending`` ``(E, *edges)`` (``None``: every edge)
        send ``value`` (broadcast to the held shape); returns what the receivers hold afterwards
        (inactive: ``value`` itself)."""
        if not self.active:
            return value
        self._slot(np.broadcast_to(value, self.shape), sending)
        return self.value

    def receive(self, value: np.ndarray) -> np.ndarray:
        """What the receivers hold now: ``value`` (the messages as sent) on an inactive channel."""
        return self.value if self.active else value

    def deliver(self, sending: np.ndarray) -> np.ndarray:
        """One slot of a channel of arrival instants: the mask of the ``sending`` edges whose
        message arrives (inactive: ``sending`` itself)."""
        if not self.active:
            return sending
        return self._slot(None, sending).reshape(np.shape(sending))

    # ---- what the simulator reports -----------------------------------------
    def lost_by_agent(self) -> np.ndarray:
        """Messages lost since the reset, per receiving agent ``(E, N)`` (float)."""
        if self.receivers is None:
            return np.repeat(self.lost.sum(-1, dtype=float)[:, None], self.n_agents, axis=1)
        out = np.zeros((len(self.lost), self.n_agents))
        np.add.at(out, (slice(None), self.receivers), self.lost)
        return out

    def summary_counts(self, env_ids: int | np.ndarray) -> dict[str, Any]:
        """``messages_sent`` and ``messages_lost`` of ``env_ids`` (totals over the env's edges):
        Python ints for one env id, int64 columns for an array of them; ``{}`` when the channel
        drops nothing (the paper's network: the nominal summaries keep their keys)."""
        if not self.counts:
            return {}
        sent, lost = self.sent[env_ids].sum(axis=-1), self.lost[env_ids].sum(axis=-1)
        if np.ndim(sent) == 0:
            return {"messages_sent": int(sent), "messages_lost": int(lost)}
        return {"messages_sent": sent, "messages_lost": lost}


def refuse_undeclared_messages(config: Any, task_name: str) -> None:
    """Raise :class:`ConfigError` naming the key when ``config`` configures message effects for
    a task that declares no messages."""
    settings = channel_settings(config, "message")
    if settings:
        label = next(iter(settings.values()))[0]
        raise ConfigError(f"{label}: {task_name} declares no messages (its robots exchange none), "
                          f"so there is nothing to lose or delay")

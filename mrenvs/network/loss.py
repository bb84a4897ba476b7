"""Message loss on network edges: per-edge Bernoulli drops and Gilbert-Elliott bursts.

Every task with a network (a sampled link, a graph, a delayed ring, an event-triggered
channel) can lose messages on its edges. Each edge of each env is a two-state Markov chain,
the Gilbert-Elliott channel: in the *good* state a message is dropped with probability ``p``,
in the *bad* (burst) state with probability ``p_burst``; at every transmission slot the chain
enters a burst with probability ``burst_start`` and leaves it with ``burst_end``. With
``burst_start = 0`` the edge never leaves the good state: independent Bernoulli(``p``) drops.
The mean burst lasts ``1 / burst_end`` slots and the stationary fraction of slots in a burst
is ``burst_start / (burst_start + burst_end)``.

A receiver that loses a message keeps the last one it received (a held sample, a held
neighbour state, a held actuator command): the simulator's message channel does the holding
(:mod:`mrenvs.core.channels`, the effect :mod:`mrenvs.network.effects.message_loss`).
:class:`MessageLoss` counts, per edge, the messages sent and lost since the reset; the episode
summary of every task with a ``message_loss`` carries their totals over its lossy edges,
``messages_sent`` and ``messages_lost`` (without a loss model the keys are absent, so the
nominal summaries are unchanged). Only transmissions through the channel count: the messages
of the reset instant, which always arrive (a task's first sample or neighbour state), are not
transmissions, so at ``p = 1`` ``messages_lost == messages_sent``.

The configuration key (``message_loss`` of the tasks) is ``None`` (no loss model, the
paper's network), a probability ``p`` (Bernoulli drops), or a mapping with any of the keys
of :class:`LossSpec`, e.g. ``{"p": 0.05, "burst_start": 0.02, "burst_end": 0.2}``.

Randomness: each env's channel draws from a generator spawned from that env's seeded
generator at reset (``Generator.spawn``), so the loss pattern is fixed by the seed, leaves the
env's own draws (initial states) untouched, and row ``i`` of a batch loses exactly what the
single env seeded ``seed + i`` loses. Every edge draws at every slot, sent or not, so the
pattern does not depend on what the policy does.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..core.config import ConfigError, is_number, plain


@dataclasses.dataclass(frozen=True)
class LossSpec:
    """The Gilbert-Elliott channel of every edge (see the module docs); probabilities in [0, 1]."""

    p: float = 0.0            # drop probability in the good state
    burst_start: float = 0.0  # P(good -> bad) per slot
    burst_end: float = 1.0    # P(bad -> good) per slot
    p_burst: float = 1.0      # drop probability in a burst

    @property
    def bursty(self) -> bool:
        return self.burst_start > 0.0


LOSS_KEYS = tuple(f.name for f in dataclasses.fields(LossSpec))


def loss_spec(value: Any, name: str = "message_loss") -> LossSpec | None:
    """The :class:`LossSpec` of a configuration value (``None``: no loss model); raises
    :class:`~mrenvs.core.config.ConfigError` naming ``name`` on anything else."""
    value = plain(value)
    if value is None:
        return None
    if is_number(value):
        fields = {"p": value}
    elif isinstance(value, Mapping):
        unknown = sorted(map(str, set(value) - set(LOSS_KEYS)))
        if unknown:
            raise ConfigError(f"{name}: unknown key(s) {unknown}; keys are {list(LOSS_KEYS)}")
        fields = {k: plain(v) for k, v in value.items()}
    else:
        raise ConfigError(f"{name} must be None, a drop probability in [0, 1] or a mapping with keys "
                          f"{list(LOSS_KEYS)}, got {value!r}")
    for key, v in fields.items():
        if not is_number(v) or not 0.0 <= v <= 1.0:
            raise ConfigError(f"{name}[{key!r}] must be a probability in [0, 1], got {v!r}")
    spec = LossSpec(**{k: float(v) for k, v in fields.items()})
    if spec.bursty and spec.burst_end == 0.0:
        raise ConfigError(f"{name}: burst_end must be > 0 when burst_start > 0 (a burst that never "
                          f"ends), got {value!r}")
    return spec


def _child(rng: np.random.Generator) -> np.random.Generator:
    """A generator fixed by ``rng``'s seed that does not advance ``rng``'s own stream."""
    return rng.spawn(1)[0]


class MessageLoss:
    """Gilbert-Elliott loss on ``n_edges`` edges of ``num_envs`` envs (see the module docs).

    Protocol: :meth:`reset` the rows of a reset (every edge good, counters zero), then at every
    transmission slot :meth:`transmit` the mask of edges that send; it returns the mask of the
    messages that arrive and counts :attr:`sent` and :attr:`lost` per ``(env, edge)``.
    """

    def __init__(self, spec: LossSpec, num_envs: int, n_edges: int) -> None:
        self.spec = spec
        self.shape = (num_envs, n_edges)
        self.burst = np.zeros(self.shape, dtype=bool)  # the chain is in its bad state
        self.sent = np.zeros(self.shape, dtype=np.int64)
        self.lost = np.zeros(self.shape, dtype=np.int64)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        for k, e in enumerate(np.asarray(env_ids, dtype=np.int64).tolist()):
            self._rngs[e] = _child(rngs[k])
        self.burst[env_ids] = False
        self.sent[env_ids] = 0
        self.lost[env_ids] = 0

    def _uniforms(self) -> np.ndarray:
        """``(2, E, n_edges)`` uniforms: the chain's transition, then the drop (one generator per env)."""
        draws = 2 if self.spec.bursty else 1
        out = np.empty((draws,) + self.shape)
        for e, rng in enumerate(self._rngs):
            if rng is None:  # not reset yet: nothing is lost
                out[:, e] = 1.0
            else:
                out[:, e] = rng.random((draws, self.shape[1]))
        return out

    def transmit(self, sending: np.ndarray) -> np.ndarray:
        """One slot: ``sending`` ``(E, n_edges)`` bool; returns the delivered mask (same shape)."""
        spec = self.spec
        sending = np.asarray(sending, dtype=bool)
        u = self._uniforms()
        if spec.bursty:
            switch = np.where(self.burst, u[1] < spec.burst_end, u[1] < spec.burst_start)
            self.burst ^= switch
            p_drop = np.where(self.burst, spec.p_burst, spec.p)
        else:
            p_drop = spec.p
        dropped = sending & (u[0] < p_drop)
        self.sent += sending
        self.lost += dropped
        return sending & ~dropped

    def lost_by_receiver(self, receiver: np.ndarray, n_agents: int) -> np.ndarray:
        """Messages lost so far per receiving agent ``(E, n_agents)`` (float), for the metrics;
        ``receiver[k]`` is the agent at the end of edge ``k``."""
        out = np.zeros((self.shape[0], n_agents))
        np.add.at(out, (slice(None), np.asarray(receiver)), self.lost)
        return out

"""First-order consensus of single integrators over a fixed undirected graph.

The walk-through task of docs/CONTRIBUTING_TASKS.md: the smallest complete mrenvs task. This
file is its task module, ``mrenvs/tasks/consensus.py`` in the package; its versioned module is
``../consensus_v0.py`` (``mrenvs/consensus_v0.py``).

``N`` agents ``agent_0 ... agent_{N-1}`` move in ``R^d`` as single integrators (1)::

    x_i' = u_i,    |u_i,c| <= u_max  (each coordinate c)

over a fixed undirected graph with adjacency ``a_ij`` in ``{0, 1}`` (``"ring"``: ``i ~ i +- 1
mod N``; ``"complete"``: all pairs). The team should agree, ``x_i = x_j`` for all ``i, j``.
The consensus protocol (2) ``u_i = -k sum_j a_ij (x_i - x_j)`` reaches it: unsaturated, the
disagreement ``x - 1 x_bar`` decays as ``exp(-k L t)`` (``L = D - A``), at least at the
rate ``k lambda_2(L)`` (3), and the average ``x_bar`` stays where it started.

Observation of agent ``i`` (float32; read it by name through ``obs_layout``):

=====================  ============  ==================================================
field                  width         meaning
=====================  ============  ==================================================
``position``           ``d``         own state ``x_i``
``neighbour_offsets``  ``deg * d``   ``x_j - x_i`` for every neighbour ``j`` in ascending
                                     order (``params.neighbours[i]``), ``d`` columns each
=====================  ============  ==================================================

States are saturated at ``BOUND`` (m) in observations, offsets at ``2 BOUND``.

Action of agent ``i``: ``u_i``, normalised to ``[-1, 1]^d`` and mapped onto
``[-u_max, u_max]^d``. Reward of every agent per step: ``-delta * step_dt`` with the
disagreement ``delta = sqrt(1/N sum_i |x_i - x_bar|^2)`` (m).

Per-step metrics: ``deviation`` ``|x_i - x_bar|`` and ``disagreement`` ``delta``.
Episode summary: ``disagreement_final``, ``disagreement_max``, ``settling_time`` (the
first time after which ``delta < settle_tolerance``; None if it never settles) and
``control_effort`` (``int sum_i |u_i|^2 dt``).

Configuration: ``n_agents`` (5, >= 3), ``dim`` (2), ``graph`` ("ring" | "complete"),
``gain`` ``k`` of (2) (1.0, public), ``u_max`` (1.0), ``spread`` (initial states uniform in
``[-spread, spread]^d``, 5.0), ``settle_tolerance`` (0.05 m), ``dt`` (0.1 s), ``substeps``
(1: the input is held, so one RK4 step integrates (1) exactly), ``episode_time`` (20 s).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from mrenvs.core.config import TaskConfig, check_choice, check_int, check_positive
from mrenvs.core.integrator import State
from mrenvs.core.layout import Layout
from mrenvs.core.linalg import reduce_short_axis
from mrenvs.core.stats import EpisodeStats, Integral, Last, Maximum, SettlingTime
from mrenvs.core.task import Task

#: States are saturated at this magnitude in observations and the global state (m).
BOUND = 100.0


def graph_adjacency(graph: str, n: int) -> np.ndarray:
    """``A (N, N)`` of the undirected ``"ring"`` or ``"complete"`` graph (``a_ij`` in {0, 1})."""
    if graph == "complete":
        return np.ones((n, n)) - np.eye(n)
    i = np.arange(n)
    a = np.zeros((n, n))
    a[i, (i + 1) % n] = a[(i + 1) % n, i] = 1.0
    return a


def algebraic_connectivity(adjacency: np.ndarray) -> float:
    """``lambda_2`` of ``L = D - A``, the slowest rate of (3) per unit gain."""
    laplacian = np.diag(adjacency.sum(axis=1)) - adjacency
    return float(np.linalg.eigvalsh(laplacian)[1])


@dataclasses.dataclass(frozen=True)
class ConsensusConfig(TaskConfig):
    n_agents: int = 5
    dim: int = 2
    graph: str = "ring"
    gain: float = 1.0
    u_max: float = 1.0
    spread: float = 5.0
    settle_tolerance: float = 0.05
    dt: float = 0.1
    substeps: int = 1

    def validate(self) -> None:
        super().validate()
        check_int(self, "n_agents", 3)  # a ring of fewer has no two distinct neighbours
        check_int(self, "dim", 1)
        check_choice(self, "graph", ("ring", "complete"))
        check_positive(self, "gain", "u_max", "spread", "settle_tolerance")


@dataclasses.dataclass(frozen=True)
class ConsensusParams:
    """Public parameters: what a policy may know besides its observation (``env.public.params``)."""

    n_agents: int
    dim: int
    gain: float            # k of (2)
    adjacency: np.ndarray  # (N, N)
    neighbours: np.ndarray  # (N, deg): the order of the neighbour_offsets field
    lambda_2: float        # algebraic connectivity of the graph


class Consensus(Task):
    __doc__ = __doc__
    name = "consensus"
    version = 0
    Config = ConsensusConfig
    default_episode_time = 20.0

    def __init__(self, config: ConsensusConfig, num_envs: int) -> None:
        super().__init__(config, num_envs)
        n, d = config.n_agents, config.dim
        adjacency = graph_adjacency(config.graph, n)
        self.neighbours = np.array([np.flatnonzero(row) for row in adjacency])  # both graphs are regular
        self.agents = [f"agent_{i}" for i in range(n)]
        self.params = ConsensusParams(n, d, config.gain, adjacency, self.neighbours,
                                      algebraic_connectivity(adjacency))
        self.obs_layout = Layout(("position", d), ("neighbour_offsets", self.neighbours.shape[1] * d))
        low, high = self.obs_layout.bounds(position=(-BOUND, BOUND),
                                           neighbour_offsets=(-2 * BOUND, 2 * BOUND))
        self.obs_low, self.obs_high = low.astype(np.float32), high.astype(np.float32)
        self.act_high = np.full(d, config.u_max)
        self.act_low = -self.act_high
        self.state_high = np.full(n * d, BOUND, dtype=np.float32)
        self.state_low = -self.state_high
        self.x = {"position": np.zeros((num_envs, n, d))}
        self.u = np.zeros((num_envs, n, d))
        self.obs = self.obs_layout.zeros(num_envs, n)  # named views, written in place by observe()
        self.stats = EpisodeStats(
            num_envs, self.step_dt,
            disagreement_final=Last(), disagreement_max=Maximum(),
            settling_time=SettlingTime(config.settle_tolerance), control_effort=Integral(),
        )
        self._measure()

    # ---- hooks, in the order the simulator calls them --------------------------------
    def reset(self, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        c = self.config
        self.x["position"][env_ids] = np.stack(
            [rng.uniform(-c.spread, c.spread, (c.n_agents, c.dim)) for rng in rngs])
        self.u[env_ids] = 0.0
        self.stats.reset(env_ids)
        self._measure()
        restarted = np.zeros(self.num_envs, dtype=bool)
        restarted[env_ids] = True
        self._update_stats(rows=restarted)

    def derivative(self, t: np.ndarray, x: State) -> State:
        return {"position": self.u}  # (1), the input held over the period

    def post_step(self) -> None:
        self._measure()
        effort = reduce_short_axis(np.add, self.u * self.u, (1, 2))  # sum_i |u_i|^2
        self._update_stats(control_effort=effort)

    def observe(self) -> np.ndarray:
        x, obs = self.x["position"], self.obs
        offsets = x[:, self.neighbours] - x[:, :, None]  # (E, N, deg, d): x_j - x_i
        # reshaped to the views' shapes (a width-1 field, position with d = 1, has no last axis)
        obs.position = x.reshape(obs.position.shape)
        obs.neighbour_offsets = offsets.reshape(obs.neighbour_offsets.shape)
        return obs.array

    def reward(self) -> np.ndarray:
        return np.repeat(-self.disagreement[:, None] * self.step_dt, self.n_agents, axis=1)

    def metrics(self) -> dict[str, np.ndarray]:
        return {"deviation": self.deviation,
                "disagreement": np.repeat(self.disagreement[:, None], self.n_agents, axis=1)}

    def summary(self, env_id: int) -> dict[str, Any]:
        return self.stats.summary(env_id)

    def summaries(self, env_ids: np.ndarray) -> list[dict[str, Any]]:
        return self.stats.summaries(env_ids)

    def global_state(self) -> np.ndarray:
        return self.x["position"].reshape(self.num_envs, -1)

    def draw(self, ax: Any, env_id: int, trail: np.ndarray | None = None) -> None:
        """The agents (first two coordinates, numbered), the graph's edges and the average ``+``,
        in a square frame around the team; no trails (``positions()`` is left at the base
        class's None)."""
        p = self.x["position"][env_id]
        p = p[:, :2] if p.shape[1] >= 2 else np.c_[p, np.zeros(len(p))]
        for i, j in zip(*np.nonzero(np.triu(self.params.adjacency))):
            ax.plot(p[[i, j], 0], p[[i, j], 1], color="0.7", lw=1, zorder=1)
        ax.scatter(p[:, 0], p[:, 1], s=40, zorder=2)
        for i, (x, y) in enumerate(p):
            ax.annotate(f"robot {i}", (x, y), xytext=(3, 3), textcoords="offset points", fontsize=7)
        centre = p.mean(axis=0)
        ax.plot(*centre, "k+", ms=10)
        half = 1.2 * float(np.abs(p - centre).max()) + 1e-3  # the team, whatever its spread
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
        ax.set_title(f"t = {self.t[env_id]:.1f} s, disagreement {self.disagreement[env_id]:.3f} m")

    # ---- helpers -------------------------------------------------------------------
    def _measure(self) -> None:
        """``deviation = |x_i - x_bar|`` ``(E, N)`` and ``disagreement = delta`` ``(E,)``;
        sums in index order (:func:`reduce_short_axis`), so a row never depends on the batch."""
        x = self.x["position"]
        mean = reduce_short_axis(np.add, x, 1) / self.n_agents
        offset = x - mean[:, None, :]
        self.deviation = np.sqrt(reduce_short_axis(np.add, offset * offset, 2))
        self.disagreement = np.sqrt(reduce_short_axis(np.add, self.deviation**2, 1) / self.n_agents)

    def _update_stats(self, rows: np.ndarray | None = None, **values: np.ndarray) -> None:
        delta = self.disagreement
        self.stats.update(self.t, rows=rows, disagreement_final=delta, disagreement_max=delta,
                          settling_time=delta, **values)

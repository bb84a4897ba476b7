"""Directed communication graphs of a leader-follower network, fixed or switching, batched.

Conventions (follower indices ``0..N-1``, the leader is separate):

* ``a_ij > 0`` iff follower ``i`` receives follower ``j``'s data (``a_ii = 0``);
* ``b_i > 0`` iff follower ``i`` receives the leader's data (it is "pinned");
* ``d_i = sum_j a_ij`` (in-degree), ``L = D - A`` (Laplacian), ``B = diag(b)``,
  ``H = L + B``.

A network can track the leader only if every follower is reachable from the leader
along directed edges (leader -> pinned follower -> ... ), i.e. the augmented graph
contains a directed spanning tree rooted at the leader. :class:`LeaderGraph` checks
the shapes and signs; :func:`check_spanning_tree` rejects graphs without such a tree
with the followers that cannot be reached. :class:`SwitchingGraph` is a periodic
sequence of such graphs (graph ``k`` is in force on ``[k P, (k+1) P)`` modulo the
sequence), evaluated batched over envs.

The batched helpers take ``A (E, N, N)``, ``b (E, N)`` and signals ``x (E, N, d)``:
:func:`neighbour_sum` is ``sum_j a_ij x_j``, :func:`disagreement` the local
neighbourhood error ``sum_j a_ij (x_i - x_j) + b_i (x_i - x0)`` (= ``(H x)_i - b_i x0``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..core.linalg import reduce_short_axis


class GraphError(ValueError):
    """An invalid graph: wrong shape, negative or non-finite weights, self-loops, or no
    spanning tree rooted at the leader."""


@dataclasses.dataclass(frozen=True)
class LeaderGraph:
    """One directed leader-follower graph: ``adjacency (N, N)`` and ``pinning (N,)``."""

    adjacency: np.ndarray
    pinning: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        a = np.array(self.adjacency, dtype=float)
        b = np.array(self.pinning, dtype=float).reshape(-1)
        label = f"graph {self.name!r}" if self.name else "graph"
        if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] < 1:
            raise GraphError(f"{label}: adjacency must be a square (N, N) matrix, got shape {a.shape}")
        if b.shape != (a.shape[0],):
            raise GraphError(f"{label}: pinning vector must have {a.shape[0]} entries, got {b.shape}")
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise GraphError(f"{label}: weights must be finite")
        if (a < 0).any() or (b < 0).any():
            raise GraphError(f"{label}: weights must be >= 0")
        if np.any(np.diag(a) != 0):
            raise GraphError(f"{label}: self-loops are not allowed (a_ii must be 0)")
        a.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "adjacency", a)
        object.__setattr__(self, "pinning", b)

    @property
    def n(self) -> int:
        return self.adjacency.shape[0]

    @property
    def in_degree(self) -> np.ndarray:
        """``d_i = sum_j a_ij``, shape ``(N,)``."""
        return self.adjacency.sum(axis=1)

    @property
    def laplacian(self) -> np.ndarray:
        """``L = D - A``."""
        return np.diag(self.in_degree) - self.adjacency

    @property
    def H(self) -> np.ndarray:
        """``H = L + B`` (the leader-follower matrix)."""
        return self.laplacian + np.diag(self.pinning)

    def reachable(self) -> np.ndarray:
        """Boolean ``(N,)``: followers reachable from the leader along directed edges."""
        return reachable_from_leader(self.adjacency, self.pinning)

    def has_spanning_tree(self) -> bool:
        """Whether the graph contains a directed spanning tree rooted at the leader."""
        return bool(self.reachable().all())

    def edges(self) -> list[tuple[str, str]]:
        """``(sender, receiver)`` pairs, the leader as ``"0"``, followers as ``"1".."N"``."""
        out = [("0", str(i + 1)) for i in np.flatnonzero(self.pinning)]
        rows, cols = np.nonzero(self.adjacency)
        out += [(str(j + 1), str(i + 1)) for i, j in zip(rows, cols)]
        return out


def reachable_from_leader(adjacency: np.ndarray, pinning: np.ndarray) -> np.ndarray:
    """Followers reachable from the leader: ``(..., N)`` booleans for ``A (..., N, N)``, ``b (..., N)``.

    Breadth-first over the edges ``leader -> i`` (``b_i > 0``) and ``j -> i`` (``a_ij > 0``),
    as ``N`` boolean matrix-vector products.
    """
    edge = np.asarray(adjacency) > 0
    reach = np.asarray(pinning) > 0
    for _ in range(edge.shape[-1]):
        reach = reach | (edge & reach[..., None, :]).any(axis=-1)
    return reach


def check_spanning_tree(graph: LeaderGraph, where: str = "graph") -> None:
    """Raise :class:`GraphError` unless ``graph`` has a spanning tree rooted at the leader."""
    reach = graph.reachable()
    if not reach.all():
        lost = [int(i) + 1 for i in np.flatnonzero(~reach)]
        raise GraphError(
            f"{where}: no directed spanning tree rooted at the leader; follower(s) {lost} "
            f"(1-based) cannot be reached from the leader (edges: {graph.edges()})"
        )


def as_leader_graph(graph: Any, name: str = "") -> LeaderGraph:
    """A :class:`LeaderGraph` from itself, a pair ``(A, b)`` or a dict ``{"A": .., "b": ..}``."""
    if isinstance(graph, LeaderGraph):
        return graph
    if isinstance(graph, dict):
        try:
            return LeaderGraph(graph["A"], graph["b"], name=name)
        except KeyError as exc:
            raise GraphError(f"graph {name!r}: a dict graph needs keys 'A' and 'b'") from exc
    try:
        a, b = graph
    except (TypeError, ValueError) as exc:
        raise GraphError(f"graph {name!r}: expected a LeaderGraph, a pair (A, b) or a dict "
                         f"{{'A': A, 'b': b}}, got {type(graph).__name__}") from exc
    return LeaderGraph(a, b, name=name)


class SwitchingGraph:
    """A periodic sequence of leader-follower graphs, each held for ``period`` seconds.

    Graph ``k mod K`` is in force on ``[k period, (k+1) period)``; a single graph is a
    fixed topology. Every graph is checked (:func:`check_spanning_tree`) unless
    ``require_spanning_tree=False``.
    """

    def __init__(self, graphs: Sequence[Any], period: float = 10.0,
                 require_spanning_tree: bool = True) -> None:
        if isinstance(graphs, (LeaderGraph, dict)):
            graphs = [graphs]
        graphs = list(graphs)
        if not graphs:
            raise GraphError("a switching graph needs at least one graph")
        if not (isinstance(period, (int, float)) and np.isfinite(period) and period > 0):
            raise GraphError(f"switching period must be a finite number > 0, got {period!r}")
        self.graphs = [as_leader_graph(g, name=str(k)) for k, g in enumerate(graphs)]
        n = self.graphs[0].n
        for k, g in enumerate(self.graphs):
            if g.n != n:
                raise GraphError(f"graph {k} has {g.n} followers, graph 0 has {n}")
            if require_spanning_tree:
                check_spanning_tree(g, where=f"graph {k} of the sequence")
        self.n = n
        self.period = float(period)
        self.A = np.stack([g.adjacency for g in self.graphs])  # (K, N, N)
        self.b = np.stack([g.pinning for g in self.graphs])  # (K, N)
        self.degree = self.A.sum(axis=2)  # (K, N)
        self._slots: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, list]] = {}
        self._side_by_side: dict[tuple[int, int], np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.graphs)

    def index_at(self, t: np.ndarray | float) -> np.ndarray:
        """Index of the graph in force at ``t`` (batched; a switching instant belongs to the
        new graph, with a 1e-9 relative tolerance for times on the step grid)."""
        k = np.floor(np.asarray(t, dtype=float) / self.period + 1e-9).astype(np.int64)
        return np.mod(k, len(self.graphs))

    def at(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """``(A (..., N, N), b (..., N))`` in force at ``t``."""
        k = self.index_at(t)
        return self.A[k], self.b[k]

    def disagreement_at(self, t: np.ndarray) -> DisagreementOperator:
        """The :class:`DisagreementOperator` of the graphs in force at ``t (E,)``."""
        return DisagreementOperator.indexed(self, self.index_at(t))

    def neighbour_slots(self, k: int, d: int) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """Graph ``k`` as right factors of flattened ``(E, N d)`` signals: ``(D, P, [W_s])`` with
        ``x D = (d_i + b_i) x_i``, ``x0 P = b_i x0`` and ``x W_s = a_ij x_j`` for the ``s``-th
        in-neighbour ``j`` of ``i`` (ascending ``j``; zero when ``i`` has fewer). Every column
        of every factor has at most one non-zero, so a product with it is exact: one rounded
        multiplication, whatever the BLAS kernel, the batch size or the summation order."""
        if (k, d) not in self._slots:
            n, a = self.n, self.A[k]
            eye = np.eye(d)
            diagonal = np.kron(np.diag(self.degree[k] + self.b[k]), eye)
            pinning = np.kron(self.b[k][None, :], eye)
            columns = [np.flatnonzero(a[i] > 0) for i in range(n)]
            factors = []
            for s in range(max((len(c) for c in columns), default=0)):
                w = np.zeros((n, n))  # w[j, i] = a_ij for the s-th neighbour j of i
                for i, c in enumerate(columns):
                    if len(c) > s:
                        w[c[s], i] = a[i, c[s]]
                factors.append(np.kron(w, eye))
            self._slots[(k, d)] = (diagonal, pinning, factors)
        return self._slots[(k, d)]

    def side_by_side(self, k: int, d: int) -> np.ndarray:
        """The diagonal factor and the neighbour factors of :meth:`neighbour_slots`, as the
        column blocks of one ``(N d, (1 + S) N d)`` matrix (kept)."""
        key = (k, d)
        if key not in self._side_by_side:
            diagonal, _, factors = self.neighbour_slots(k, d)
            self._side_by_side[key] = np.ascontiguousarray(np.concatenate([diagonal, *factors], axis=1))
        return self._side_by_side[key]


# ---- batched helpers --------------------------------------------------------
def neighbour_sum(adjacency: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``sum_j a_ij x_j`` for ``A (E, N, N)`` and ``x (E, N, d)``."""
    return np.matmul(adjacency, x)


class DisagreementOperator:
    """``x -> sum_j a_ij (x_i - x_j) + b_i (x_i - x0)`` for a graph ``(A, b)`` held fixed.

    ``A (E, N, N)`` (or ``(N, N)``), ``b (E, N)``. The plain form is
    :func:`reference_disagreement`; this one computes ``(d_i + b_i) x_i - b_i x0`` and then
    subtracts ``a_ij x_j`` for ``j = 0..N-1``, in that order. The degrees and the neighbour
    columns are prepared once, so an observer that applies the same graph at every RK4
    stage pays for them once per control period. The neighbour sum is written term by
    term because a batched ``(N, N)`` matmul and a reduction over a short axis both run
    row by row in NumPy, while each term here is one call over the whole batch.

    :meth:`indexed` (graph ``index[e]`` of a :class:`SwitchingGraph` in env ``e``) needs
    no per-env preparation: each term is a BLAS product of the flattened ``(E, N d)`` rows
    with a factor that has one non-zero per column (:meth:`SwitchingGraph.neighbour_slots`),
    so every product is exact, and the terms are subtracted in the same order as here:
    ``(d_i + b_i) x_i - b_i x0``, then the neighbours in ascending ``j``. Both agree bit for
    bit (up to the sign of a zero), and a row never depends on the batch size (a general
    BLAS product sums in a kernel-dependent order).
    """

    def __init__(self, adjacency: np.ndarray, pinning: np.ndarray) -> None:
        n = adjacency.shape[-1]
        degree = reduce_short_axis(np.add, adjacency, -1)
        self._diagonal = (degree + pinning)[..., None]
        self._pinning = pinning[..., None]
        self._columns = [np.ascontiguousarray(adjacency[..., j, None]) for j in range(n)]
        self._network: SwitchingGraph | None = None

    @classmethod
    def indexed(cls, network: SwitchingGraph, index: np.ndarray) -> DisagreementOperator:
        """Graph ``index[e]`` of ``network`` in env ``e`` (``index (E,)`` integers)."""
        op = cls.__new__(cls)
        op._network = network
        index = np.asarray(index)
        first = int(index.flat[0])
        # the usual case: envs stepped in lock-step share the graph in force
        op._groups = ([(first, slice(None))] if np.all(index == first)
                      else [(int(k), index == k) for k in np.unique(index)])
        return op

    def __call__(self, x: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """``x (E, N, d)``, leader ``x0 (E, d)`` -> ``(E, N, d)``; equals ``(H x)_i - b_i x0``."""
        if self._network is not None:
            return self._by_edges(x, x0)
        out = self._diagonal * x - self._pinning * x0[..., None, :]
        for j, column in enumerate(self._columns):
            out -= column * x[..., j, None, :]
        return out

    def apply_each(self, *pairs: tuple[np.ndarray, np.ndarray]) -> list[np.ndarray]:
        """``[self(x, x0) for x, x0 in pairs]``. Where one graph is in force in every env
        and the signals share a shape, the indexed operator applies it to all of them in
        one product (every entry of it one exact multiplication, so each result is the one
        it has alone)."""
        shape = pairs[0][0].shape
        if (self._network is None or len(self._groups) != 1 or len(pairs) < 2
                or any(x.shape != shape for x, _ in pairs)):
            return [self(x, x0) for x, x0 in pairs]
        e, d = shape[0], shape[-1]
        x = np.concatenate([x for x, _ in pairs])
        x0 = np.concatenate([x0 if x0.shape == (e, d) else np.broadcast_to(x0, (e, d)) for _, x0 in pairs])
        out = self._graph(self._groups[0][0], x, x0)
        return [out[i * e:(i + 1) * e] for i in range(len(pairs))]

    def _by_edges(self, x: np.ndarray, x0: np.ndarray) -> np.ndarray:
        if x0.shape != (x.shape[0], x.shape[-1]):
            x0 = np.broadcast_to(x0, (x.shape[0], x.shape[-1]))
        if len(self._groups) == 1:
            return self._graph(self._groups[0][0], x, x0)
        out = np.empty(x.shape, dtype=np.result_type(x, x0))
        for k, rows in self._groups:
            out[rows] = self._graph(k, x[rows], x0[rows])
        return out

    def _graph(self, k: int, x: np.ndarray, x0: np.ndarray) -> np.ndarray:
        e, n, d = x.shape
        width = n * d
        _, pinning, factors = self._network.neighbour_slots(k, d)
        # (d_i + b_i) x_i and every a_ij x_j from one product with the factors side by side
        # (each column still one exact multiplication), subtracted in the order above
        terms = x.reshape(e, width) @ self._network.side_by_side(k, d)
        out = terms[:, :width]
        out -= x0 @ pinning
        for s in range(1, len(factors) + 1):
            out -= terms[:, s * width:(s + 1) * width]
        return out.reshape(e, n, d)


def disagreement(adjacency: np.ndarray, pinning: np.ndarray, x: np.ndarray,
                 x0: np.ndarray) -> np.ndarray:
    """``sum_j a_ij (x_i - x_j) + b_i (x_i - x0)`` for ``A (E, N, N)``, ``b (E, N)``,
    ``x (E, N, d)``, leader ``x0 (E, d)``; equals ``(H x)_i - b_i x0``. For repeated use
    of one graph, build a :class:`DisagreementOperator` once."""
    return DisagreementOperator(adjacency, pinning)(x, x0)


def reference_disagreement(adjacency: np.ndarray, pinning: np.ndarray, x: np.ndarray,
                           x0: np.ndarray) -> np.ndarray:
    """The plain form of :class:`DisagreementOperator` and :func:`disagreement`, as the
    equation reads: ``e_i = sum_j a_ij (x_i - x_j) + b_i (x_i - x0)`` for ``A (..., N, N)``,
    ``b (..., N)``, ``x (..., N, d)``, ``x0 (..., d)``. It equals the kernels to rounding
    (they compute ``(d_i + b_i) x_i - b_i x0 - sum_j a_ij x_j``)."""
    a = np.asarray(adjacency, dtype=float)
    differences = x[..., :, None, :] - x[..., None, :, :]           # [..., i, j, :] = x_i - x_j
    to_neighbours = (a[..., None] * differences).sum(axis=-2)
    return to_neighbours + np.asarray(pinning)[..., None] * (x - x0[..., None, :])


def consensus_innovation(adjacency: np.ndarray, pinning: np.ndarray, y: np.ndarray,
                         y0: np.ndarray) -> np.ndarray:
    """``sum_j a_ij (y_j - y_i) + b_i (y0 - y_i)``: minus :func:`disagreement`."""
    return -disagreement(adjacency, pinning, y, y0)


def chain_graph(n: int) -> LeaderGraph:
    """The directed chain ``0 -> 1 -> 2 -> ... -> n``."""
    a = np.eye(n, k=-1)
    b = np.zeros(n)
    b[0] = 1.0
    return LeaderGraph(a, b, name="chain")


__all__ = [
    "DisagreementOperator", "GraphError", "LeaderGraph", "SwitchingGraph", "as_leader_graph", "chain_graph",
    "check_spanning_tree", "consensus_innovation", "disagreement", "neighbour_sum",
    "reachable_from_leader", "reference_disagreement",
]

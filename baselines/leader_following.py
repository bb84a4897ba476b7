"""The paper's sampled-data state feedback for leader following (eqs. 6, 9, 33;
docs/tasks/leader_following.md, "The paper's controller").

Each follower runs the law on its own observation only, read by name through
``public.obs_layout``: the sampled error ``X`` (``X_i(t_k)``, eq. 9, offsets already removed
by the environment's network), the leader's reference ``v_r``, ``w_r`` received with it and
the ``fresh`` flag, plus the task's public parameters (published gain, input box,
``h_max``, polytope half-width). The environment holds the command between samples
(zero-order hold), so the law is::

    U_k = clip(K X_i(t_k), -u_max, u_max)          (eq. 6 with the sign convention of
                                                   docs/tasks/leader_following.md, "The paper's controller")

``gain="published"`` (default) uses ``K`` of eq. 33. ``gain="lmi"`` re-solves, at every sampling instant of
every follower, the Kothare-style robust-MPC LMI of docs/tasks/leader_following.md, "The paper's controller"
(a suggestion, close to the paper's eqs. 16, 17, 20; the looped-functional blocks of eqs. 18-19 are garbled in
the paper and not used)::

    min gamma  s.t.  [[1, x^T], [x, Qb]] >= 0,  Qb >= eps I,
                     [[Z, Y], [Y^T, Qb]] >= 0,  Z_jj <= u_max_j^2,
                     vertex LMIs (DT: ZOH at h = h_max; CT: continuous) for
                     w_hat in {w_r - w~, w_r, w_r + w~}
    K_k = Y Qb^-1,   U_k = clip(K_k x, -u_max, u_max)

The problem is compiled once (cvxpy ``Parameter`` for the state and for the vertex
matrices, DPP), solved with CLARABEL (SCS as a second try); on solver failure the
published gain is used for that sample. Solve times, the number of solves and the
fallbacks are in :attr:`LeaderFollowingExpert.stats`. cvxpy is the ``lmi`` extra.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.linalg import expm

from mrenvs.faces.parallel import PublicInfo


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation: ``Phi = e^{A h}``, ``Gamma = int_0^h e^{A s} ds B``."""
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


class LMIGain:
    """The online LMI of docs/tasks/leader_following.md, "The paper's controller", compiled once;
    :meth:`solve` returns ``(K, gamma)`` or None.

    ``variant`` is ``"dt"`` (ZOH at ``h``) or ``"ct"``; ``w_offsets`` the vertices of
    ``w_hat - w_r`` (default ``(-w~, 0, +w~)``: the polytope plus its midpoint).
    """

    #: cap of the normalised squared input bound ``(u_max / ||x||)^2``
    UB2_CAP = 1e4

    def __init__(self, B: np.ndarray, u_max: np.ndarray, h: float, w_tilde: float,
                 variant: str = "dt", Q: np.ndarray | None = None, R: np.ndarray | None = None,
                 eps: float = 1e-6, w_offsets: tuple[float, ...] | None = None,
                 solver: str = "CLARABEL") -> None:
        try:
            import cvxpy as cp
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise ImportError("gain='lmi' needs cvxpy: pip install 'mrenvs[lmi]' (or pip install cvxpy)") \
                from err
        if variant not in ("dt", "ct"):
            raise ValueError(f"lmi_variant must be 'dt' or 'ct', got {variant!r}")
        self.cp = cp
        self.B = np.asarray(B, dtype=float)
        self.h = float(h)
        self.variant = variant
        self.solver = solver
        self.w_offsets = (-w_tilde, 0.0, w_tilde) if w_offsets is None else tuple(w_offsets)
        n, m = self.B.shape
        Q = np.eye(n) if Q is None else np.asarray(Q, dtype=float)
        R = np.eye(m) if R is None else np.asarray(R, dtype=float)
        Qh, Rh = _sqrtm(Q), _sqrtm(R)
        # The LMI is homogeneous: for x = c xn, (Qb, Y, Z, gamma) -> c^2 (.) maps the problem
        # with input bound u_max onto the one for the unit state xn with bound u_max / c. It
        # is solved in that normalised form (well conditioned for small states).
        self.x = cp.Parameter(n)
        self.ub2 = cp.Parameter(m, nonneg=True)
        self.u_max = np.asarray(u_max, dtype=float)
        Qb = cp.Variable((n, n), symmetric=True)
        Y = cp.Variable((m, n))
        Z = cp.Variable((m, m), symmetric=True)
        gamma = cp.Variable()
        self.Qb, self.Y, self.gamma = Qb, Y, gamma
        xc = cp.reshape(self.x, (n, 1), order="F")
        cons = [
            _sym(cp.bmat([[np.ones((1, 1)), xc.T], [xc, Qb]])) >> 0,
            Qb >> eps * np.eye(n),
            _sym(cp.bmat([[Z, Y], [Y.T, Qb]])) >> 0,
        ]
        cons += [Z[j, j] <= self.ub2[j] for j in range(m)]
        self.mats: list[tuple[Any, Any]] = []
        for _ in self.w_offsets:
            if variant == "ct":
                A = cp.Parameter((n, n))
                self.mats.append((A, None))
                AQ = A @ Qb + self.B @ Y
                M = cp.bmat([
                    [AQ + AQ.T, Qb @ Qh, Y.T @ Rh],
                    [Qh @ Qb, -gamma * np.eye(n), np.zeros((n, m))],
                    [Rh @ Y, np.zeros((m, n)), -gamma * np.eye(m)],
                ])
                cons.append(_sym(M) << -eps * np.eye(2 * n + m))
            else:
                Phi, Gam = cp.Parameter((n, n)), cp.Parameter((n, m))
                self.mats.append((Phi, Gam))
                G = Phi @ Qb + Gam @ Y
                sh = np.sqrt(self.h)
                M = cp.bmat([
                    [Qb, G.T, sh * Qb @ Qh, sh * Y.T @ Rh],
                    [G, Qb, np.zeros((n, n)), np.zeros((n, m))],
                    [sh * Qh @ Qb, np.zeros((n, n)), gamma * np.eye(n), np.zeros((n, m))],
                    [sh * Rh @ Y, np.zeros((m, n)), np.zeros((m, n)), gamma * np.eye(m)],
                ])
                cons.append(_sym(M) >> eps * np.eye(3 * n + m))
        self.problem = cp.Problem(cp.Minimize(gamma), cons)
        self._key: tuple[float, float] | None = None

    def set_reference(self, v_r: float, w_r: float) -> None:
        """Update the vertex matrices for the reference ``(v_r, w_r(t_k))`` (cached)."""
        key = (round(float(v_r), 12), round(float(w_r), 12))
        if key == self._key:
            return
        from mrenvs.tasks.leader_following import lpv_matrix

        for (P1, P2), dw in zip(self.mats, self.w_offsets):
            A = lpv_matrix(float(v_r), float(w_r) + dw)
            if self.variant == "ct":
                P1.value = A
            else:
                P1.value, P2.value = zoh(A, self.B, self.h)
        self._key = key

    def solve(self, x: np.ndarray) -> tuple[np.ndarray, float] | None:
        """``(K, gamma)`` for the state ``x``, or None when no solver succeeds (or ``x = 0``)."""
        cp = self.cp
        x = np.asarray(x, dtype=float)
        c = float(np.linalg.norm(x))
        if not np.isfinite(c) or c < 1e-300:
            return None
        self.x.value = x / c
        # bound of |K xn|; capping it is conservative (|u| <= sqrt(cap) c <= u_max still holds)
        self.ub2.value = np.minimum((self.u_max / c) ** 2, self.UB2_CAP)
        for solver in dict.fromkeys((self.solver, "CLARABEL", "SCS")):
            try:
                self.problem.solve(solver=solver)
            except (cp.error.SolverError, ValueError, ArithmeticError):
                continue
            if self.problem.status in ("optimal", "optimal_inaccurate") and self.Qb.value is not None:
                try:
                    K = np.linalg.solve(self.Qb.value.T, self.Y.value.T).T   # K = Y Qb^-1
                except np.linalg.LinAlgError:
                    continue
                if np.isfinite(K).all():
                    return K, float(self.gamma.value) * c**2
        return None


def _sym(M: Any) -> Any:
    return 0.5 * (M + M.T)


def _sqrtm(M: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return (V * np.sqrt(np.maximum(w, 0.0))) @ V.T


class LeaderFollowingExpert:
    """Batched expert: ``act(obs (E, n, 9)) -> normalised actions (E, n, 2)``.

    Options: ``gain`` ``"published"`` (eq. 33) or ``"lmi"`` (docs/tasks/leader_following.md, "The paper's
    controller"); ``lmi_variant``
    ``"dt"`` (default) or ``"ct"``; ``K`` to override the fixed gain; ``solver``
    (cvxpy solver name). ``raw`` holds the last unclipped commands ``K X`` (physical).
    """

    def __init__(self, public: PublicInfo, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                 gain: str = "published", lmi_variant: str = "dt", K: np.ndarray | None = None,
                 solver: str = "CLARABEL") -> None:
        if gain not in ("published", "lmi"):
            raise ValueError(f"gain must be 'published' or 'lmi', got {gain!r}")
        p = public.params
        ids = np.arange(p.n_agents) if agent_ids is None else np.asarray(agent_ids)
        self.public = public
        self.layout = public.obs_layout  # X, v_r, w_r, U, fresh, age
        self.num_envs = num_envs
        self.n = len(ids)
        self.K_fixed = np.asarray(p.K if K is None else K, dtype=float)
        if self.K_fixed.shape != (2, 3):
            raise ValueError(f"K must have shape (2, 3), got {self.K_fixed.shape}")
        self.u_max = np.asarray(p.u_max, dtype=float)
        self.scale = np.asarray(public.act_high, dtype=float)
        self.gain = gain
        self.lmi = None
        if gain == "lmi":
            self.lmi = LMIGain(p.B, self.u_max, p.h_max, p.w_tilde, lmi_variant, p.Q, p.R, solver=solver)
        #: per (env, follower) gain in use (the LMI one since the last sample)
        self.K = np.broadcast_to(self.K_fixed, (num_envs, self.n, 2, 3)).copy()
        self.raw = np.zeros((num_envs, self.n, 2))
        self._solved = np.zeros((num_envs, self.n), dtype=bool)
        self.stats: dict[str, Any] = {"solves": 0, "fallbacks": 0, "solve_time_total": 0.0,
                                      "solve_time_max": 0.0, "gamma_last": None}

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Forget the LMI gains of the rows ``env_ids`` (all by default)."""
        rows = slice(None) if env_ids is None else np.asarray(env_ids)
        self.K[rows] = self.K_fixed
        self._solved[rows] = False

    @property
    def mean_solve_time(self) -> float:
        """Mean LMI solve time (s), 0 before the first solve."""
        return self.stats["solve_time_total"] / max(self.stats["solves"], 1)

    def _update_gains(self, obs: np.ndarray) -> None:
        get = self.layout.get
        X, v_r, w_r = get(obs, "X"), get(obs, "v_r"), get(obs, "w_r")
        fresh = (get(obs, "fresh") > 0.5) | ~self._solved
        for e, i in zip(*np.nonzero(fresh)):  # solver calls, only at sampling instants
            self.lmi.set_reference(v_r[e, i], w_r[e, i])
            start = time.perf_counter()
            out = self.lmi.solve(X[e, i])
            dt = time.perf_counter() - start
            st = self.stats
            st["solves"] += 1
            st["solve_time_total"] += dt
            st["solve_time_max"] = max(st["solve_time_max"], dt)
            if out is None:
                st["fallbacks"] += 1
                self.K[e, i] = self.K_fixed
            else:
                self.K[e, i], st["gamma_last"] = out
            self._solved[e, i] = True

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions for observations ``(E, n, 9)``: ``clip(K X, +-u_max) / u_max``."""
        obs = np.asarray(obs, dtype=np.float64)
        if self.lmi is not None:
            self._update_gains(obs)
        X = self.layout.get(obs, "X")
        if self.lmi is None:
            U = X @ self.K_fixed.T
        else:
            U = np.einsum("enij,enj->eni", self.K, X)
        self.raw = U
        return np.clip(U, -self.u_max, self.u_max) / self.scale

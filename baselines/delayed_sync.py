"""The paper's robust output-feedback (OFB) synchronization controller (docs/tasks/delayed_sync.md, "The
paper's controller").

Each arm computes its torque from its own observation only (read by name through ``public.obs_layout``) -
joint angles ``q_i``, tracking error ``e_i``, the reference ``x_d, x_d', x_d''``, its filter signals
``r_fi, e_fi`` (computed by the environment, eqs. 3-5) and the in-neighbour's delayed message
``(e_j, r_fj)(t - T_ij(t))`` - plus the public parameters: exact link lengths and the published, wrong
parameter estimates ``theta_hat`` (docs/tasks/delayed_sync.md, "The paper's controller": 20 %, 30 %, 15 %
under-estimated for robots 1-3). It never uses ``q'``, ``x'`` or ``e'``. Per step (spec
docs/tasks/delayed_sync.md, "The paper's controller")::

    J, J+ = J^T (J J^T)^-1, N = I - J+ J, g = -2 s(q) 1, u = r_f + e + x_d'
    z    = J+ u + N g                                                        (8)
    zeta = J+'(q, z) u + N'(q, z) g + N (-2 (S^T z) 1)
           + J+ (x_d'' - (alpha + 1) r_f + (k2 - 1) e - e_f)                 (12)
    Y    = Y(q, z, zeta)   (3 x 9 regressor, eq. M3)
    nu   = gamma + Gamma |Y|_F^2                                             (robust gain, chosen)
    tau_syn = k4 (e - e_j^D) - (k1 + 1) k5 (r_f - r_fj^D)                    (14)
    tau  = Y theta_hat + J^T [ nu (k2 e - (k1 + 1) r_f) + delta tau_syn ]    (13)

with ``J+' = J'^T A^-1 - J^T A^-1 (J' J^T + J J'^T) A^-1`` (``A = J J^T``) and ``N' = -(J+' J + J+ J')`` along
``z`` (docs/tasks/delayed_sync.md, "The paper's controller"). Equations (12)-(13) are reconstructed
(docs/tasks/delayed_sync.md, "The paper's controller"; the robust term ``nu`` is a chosen form).

The regressor is :meth:`mrenvs.robots.PlanarArm.regressor` of the shared arm model (the
lumped chain is linear in its parameters), its columns reordered to eq. M3's
``[rho1, rho2, rho3, theta1, theta2, theta3, Jd1, Jd2, Jd3]``.

Options:

* ``synchronization`` (default True): ``False`` sets ``delta_ij = 0`` (Fig. 2(a)); a
  sequence gives one value per env of a batch.
* ``subtask`` (default True): ``False`` sets ``g = 0`` (Fig. 4(a)); per env as above.
* ``filter_reading`` (default: the environment's, ``public.params.filter_reading``): ``"literal"`` uses the
  bracket of docs/tasks/delayed_sync.md, "Departures from the paper", ``J+ (x_d'' - alpha r_f + k2 e)``, which
  is consistent with the literal filter; a mismatch with the environment's filter is an ablation in itself.
* ``robust`` (default True): ``False`` drops the ``Gamma |Y|^2`` term (``nu = gamma``).
* gains ``k4, k5, gamma, Gamma`` (Table I: 35, 60, 3, 0.01) and ``theta_hat``
  ``(N, 9)`` (default: the published estimates).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mrenvs.faces.parallel import PublicInfo
from mrenvs.robots.kernels import kernel_backend
from mrenvs.tasks.delayed_sync import REGRESSOR_COLUMNS, make_arm


def _per_env(value: bool | Sequence[bool], num_envs: int, name: str) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != bool or arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != num_envs):
        raise ValueError(f"{name} must be True/False or a sequence of {num_envs} booleans, "
                         f"got {value!r}")
    return np.broadcast_to(arr, (num_envs,)).astype(float)


class DelayedSyncExpert:
    """Batched expert: ``act(obs (E, n, 21)) -> normalised torques (E, n, 3)``."""

    def __init__(self, public: PublicInfo, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                 synchronization: bool | Sequence[bool] = True,
                 subtask: bool | Sequence[bool] = True, filter_reading: str | None = None,
                 robust: bool = True, k4: float = 35.0, k5: float = 60.0, gamma: float = 3.0,
                 Gamma: float = 0.01, theta_hat: np.ndarray | None = None) -> None:
        p = public.params
        ids = np.arange(p.n_agents) if agent_ids is None else np.asarray(agent_ids)
        reading = p.filter_reading if filter_reading is None else filter_reading
        if reading not in ("reconstructed", "literal"):
            raise ValueError(f"filter_reading must be 'reconstructed' or 'literal', got {reading!r}")
        for name, v in (("k4", k4), ("k5", k5), ("gamma", gamma), ("Gamma", Gamma)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        self.num_envs = num_envs
        self.sync = _per_env(synchronization, num_envs, "synchronization")[:, None, None]
        self.sub = _per_env(subtask, num_envs, "subtask")[:, None, None]
        self.literal = reading == "literal"
        self.k1, self.k2, self.alpha = p.k1, p.k2, p.alpha
        self.k4, self.k5, self.gamma = k4, k5, gamma
        self.Gamma = Gamma if robust else 0.0
        theta = p.theta_hat if theta_hat is None else np.asarray(theta_hat, dtype=float)
        if theta.shape != (p.n_agents, 9):
            raise ValueError(f"theta_hat must be ({p.n_agents}, 9), got {theta.shape}")
        self.theta_hat = theta[ids]
        lengths = p.link_lengths[ids]
        self.arm = make_arm(self.theta_hat, lengths, p.bases[ids])  # kinematics (exact)
        self.S = p.subtask_vector
        self.obs_layout = public.obs_layout
        self.scale = public.act_high
        #: ``"numba"``: :meth:`act` runs the compiled form (:mod:`baselines.delayed_sync_kernels`)
        self.backend = kernel_backend()

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """The controller is static (the filter runs in the environment): nothing to reset."""

    def torques(self, obs: np.ndarray) -> np.ndarray:
        """Physical joint torques ``(E, n, 3)`` of eq. 13.

        The matrices are nested lists of contiguous planes ``(E, n)`` of the batch (one per
        entry), so that each product is a few operations over the whole batch, and ``J+``,
        ``N``, ``J+'`` and ``N'`` are applied to vectors as products with ``J``, ``J'`` and
        ``A^-1`` instead of being formed (a third of the operations). The same equations as
        :meth:`reference_torques` (the plain form on stacks of matrices), equal to it to
        rounding (tests/test_fast_paths.py); elementwise only, so a row never depends on the
        batch."""
        obs = np.asarray(obs, dtype=np.float64)
        f = self.obs_layout.bind(obs)                                # the observation, by name
        q, e, xd_dot, xd_ddot = f.q, f.e, f.xd_dot, f.xd_ddot
        rf, ef, e_nb, rf_nb = f.r_f, f.e_f, f.neighbour_e, f.neighbour_r_f
        k1, k2, alpha = self.k1, self.k2, self.alpha

        jac = _planes(self.arm.jacobian(q))                          # J, 2 x 3
        jt = _transpose(jac)
        a = _pmm(jac, jt)                                            # A = J J^T
        det = a[0][0] * a[1][1] - a[0][1] * a[1][0]
        a_inv = [[a[1][1] / det, -a[0][1] / det], [-a[1][0] / det, a[0][0] / det]]

        def pinv(v: list) -> list:                                   # J+ v = J^T (A^-1 v)
            return _pmv(jt, _pmv(a_inv, v))

        # the task-space signals as planes: every elementwise step below reads contiguous memory
        e, rf, ef, xd_dot, xd_ddot = (_columns(v) for v in (e, rf, ef, xd_dot, xd_ddot))
        e_nb, rf_nb = _columns(e_nb), _columns(rf_nb)
        u = [rf[k] + e[k] + xd_dot[k] for k in range(2)]
        sub = self.sub[..., 0]
        g = [(-2.0 * (q @ self.S)) * 1.0 * sub] * 3                  # g(q), 0 without sub-task
        jg = _pmv(jac, g)
        z = _add(pinv(u), _sub(g, pinv(jg)))                         # eq. 8: J+ u + N g
        z_arr = np.stack(z, axis=-1)
        jd = _planes(self.arm.jacobian_dot(q, z_arr))                # J'(q, z)
        jdt = _transpose(jd)
        gdot = [(-2.0 * (z_arr @ self.S)) * 1.0 * sub] * 3
        if self.literal:
            # docs/tasks/delayed_sync.md, "Departures from the paper"
            bracket = [xd_ddot[k] - alpha * rf[k] + k2 * e[k] for k in range(2)]
        else:
            bracket = [xd_ddot[k] - (alpha + 1.0) * rf[k] + (k2 - 1.0) * e[k] - ef[k] for k in range(2)]
        # eq. 12 with N' = -(J+' J + J+ J') and N = I - J+ J as products with vectors:
        # zeta = J+' (u - J g) + J+ (bracket - J' g - J g') + g', where
        # J+' v = J'^T A^-1 v - J+ (J' J^T + J J'^T) A^-1 v
        w = _pmv(a_inv, _sub(u, jg))
        jdt_w = _pmv(jdt, w)
        jpd_v = _sub(jdt_w, pinv(_add(_pmv(jd, _pmv(jt, w)), _pmv(jac, jdt_w))))
        rest = _sub(_sub(bracket, _pmv(jd, g)), _pmv(jac, gdot))
        zeta = _add(_add(jpd_v, pinv(rest)), gdot)
        # Y (eq. M3) entry by entry, without its entries that are zero by structure: Y theta_hat
        # and |Y|_F^2 as sums over the rest, in the order of M3's columns
        y = self.arm.regressor_planes(q, z_arr, np.stack(zeta, axis=-1))
        theta = self._theta_planes(q.shape[:-1])
        ff, y_sq = [], None
        for row in y:
            acc = None
            for entry, weight in zip((row[col] for col in REGRESSOR_COLUMNS.tolist()), theta):
                if entry is None:
                    continue
                acc = entry * weight if acc is None else acc + entry * weight
                y_sq = entry * entry if y_sq is None else y_sq + entry * entry
            ff.append(acc)
        nu = self.gamma + self.Gamma * y_sq                          # robust gain
        sync = self.sync[..., 0]
        force = []
        for k in range(2):
            tau_syn = self.k4 * (e[k] - e_nb[k]) - (k1 + 1.0) * self.k5 * (rf[k] - rf_nb[k])  # eq. 14
            force.append(nu * (k2 * e[k] - (k1 + 1.0) * rf[k]) + sync * tau_syn)
        return np.stack(_add(ff, _pmv(jt, force)), axis=-1)          # eq. 13

    def _theta_planes(self, shape: tuple[int, ...]) -> list[np.ndarray]:
        """``theta_hat`` as nine planes of the batch ``shape``, kept per shape."""
        cached = self.__dict__.get("_theta")
        if cached is None or cached[0] != shape:
            cached = (shape, _columns(np.broadcast_to(self.theta_hat, shape + (9,))))
            self.__dict__["_theta"] = cached
        return cached[1]

    def reference_torques(self, obs: np.ndarray) -> np.ndarray:
        """The plain form of :meth:`torques`: the same equations on stacks of small matrices
        (:func:`_mm`, :func:`_mv`)."""
        obs = np.asarray(obs, dtype=np.float64)
        f = self.obs_layout.bind(obs)                                # the observation, by name
        q, e, xd_dot, xd_ddot = f.q, f.e, f.xd_dot, f.xd_ddot
        rf, ef, e_nb, rf_nb = f.r_f, f.e_f, f.neighbour_e, f.neighbour_r_f
        k1, k2, alpha = self.k1, self.k2, self.alpha

        jac = self.arm.jacobian(q)                                   # (E, n, 2, 3)
        jt = np.swapaxes(jac, -1, -2)
        a_inv = _inv2(_mm(jac, jt))
        jp = _mm(jt, a_inv)                                          # J+
        null = np.eye(3) - _mm(jp, jac)                              # N
        s = q @ self.S
        g = (-2.0 * s)[..., None] * np.ones(3) * self.sub            # g(q), 0 without sub-task
        u = rf + e + xd_dot
        z = _mv(jp, u) + _mv(null, g)                                # eq. 8
        jd = self.arm.jacobian_dot(q, z)                             # J'(q, z)
        jdt = np.swapaxes(jd, -1, -2)
        jpd = _mm(jdt, a_inv) - _mm(_mm(jp, _mm(jd, jt) + _mm(jac, jdt)), a_inv)   # J+'
        nd = -(_mm(jpd, jac) + _mm(jp, jd))                          # N'
        gdot = (-2.0 * (z @ self.S))[..., None] * np.ones(3) * self.sub
        if self.literal:
            # docs/tasks/delayed_sync.md, "Departures from the paper"
            bracket = xd_ddot - alpha * rf + k2 * e
        else:
            bracket = xd_ddot - (alpha + 1.0) * rf + (k2 - 1.0) * e - ef
        zeta = _mv(jpd, u) + _mv(nd, g) + _mv(null, gdot) + _mv(jp, bracket)   # eq. 12
        y = self.arm.regressor(q, z, zeta)[..., REGRESSOR_COLUMNS]    # Y (E, n, 3, 9), eq. M3
        ff = _mv(y, self.theta_hat)                                  # Y theta_hat
        nu = self.gamma + self.Gamma * (y**2).sum(axis=(-1, -2))     # robust gain
        force = nu[..., None] * (k2 * e - (k1 + 1.0) * rf)
        tau_syn = self.k4 * (e - e_nb) - (k1 + 1.0) * self.k5 * (rf - rf_nb)   # eq. 14
        force = force + self.sync * tau_syn
        return ff + _mv(jt, force)                                   # eq. 13

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions for observations ``(E, n, 21)``: :meth:`torques` over the bound,
        or, under the numba kernel backend (:mod:`mrenvs.robots.kernels`), the same equations
        compiled (:func:`baselines.delayed_sync_kernels.actions`, equal to rounding)."""
        if self.backend == "numba":
            from .delayed_sync_kernels import actions  # imports numba

            return actions(self, obs)
        return self.torques(obs) / self.scale


def _mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for stacks of small matrices ``(..., r, k) @ (..., k, c)``, entry by entry on
    planes of the batch: NumPy's ``matmul`` runs a stack one small matrix at a time (about 4x
    slower at 1024 x 3 arms). The sums run in index order, so a row never depends on the
    batch; they agree with ``matmul`` (:func:`_mm_reference`) to rounding."""
    r, k = a.shape[-2:]
    c = b.shape[-1]
    out = np.empty(np.broadcast_shapes(a.shape[:-2], b.shape[:-2]) + (r, c),
                   dtype=np.result_type(a, b))
    for i in range(r):
        for j in range(c):
            acc = a[..., i, 0] * b[..., 0, j]
            for m in range(1, k):
                acc = acc + a[..., i, m] * b[..., m, j]
            out[..., i, j] = acc
    return out


def _mv(mat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """``mat @ vec`` for stacks ``(..., r, k) @ (..., k)``, as :func:`_mm` (plain form:
    :func:`_mv_reference`)."""
    return _mm(mat, vec[..., None])[..., 0]


def _planes(m: np.ndarray) -> list[list[np.ndarray]]:
    """A stack of matrices ``(..., r, c)`` as the nested list of its entries, each a
    contiguous plane ``(...)`` (one copy: the products then read contiguous memory)."""
    planes = np.ascontiguousarray(np.moveaxis(m, (-2, -1), (0, 1)))
    return [[planes[i, j] for j in range(m.shape[-1])] for i in range(m.shape[-2])]


def _columns(v: np.ndarray) -> list[np.ndarray]:
    """A stack of vectors ``(..., k)`` as its ``k`` contiguous planes."""
    planes = np.ascontiguousarray(np.moveaxis(v, -1, 0))
    return [planes[i] for i in range(v.shape[-1])]


def _transpose(m: list[list[np.ndarray]]) -> list[list[np.ndarray]]:
    return [list(col) for col in zip(*m)]


def _pmm(a: list, b: list) -> list[list[np.ndarray]]:
    """:func:`_mm` of matrices given as planes: the same products, summed in index order."""
    out = []
    for row in a:
        out_row = []
        for j in range(len(b[0])):
            acc = row[0] * b[0][j]
            for m in range(1, len(b)):
                acc = acc + row[m] * b[m][j]
            out_row.append(acc)
        out.append(out_row)
    return out


def _pmv(a: list, v: list) -> list[np.ndarray]:
    """:func:`_mv` of a matrix and a vector given as planes."""
    return [col[0] for col in _pmm(a, [[x] for x in v])]


def _add(a: list, b: list) -> list:
    return [x + y for x, y in zip(a, b)]


def _sub(a: list, b: list) -> list:
    return [x - y for x, y in zip(a, b)]


def _mm_reference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The plain form of :func:`_mm`."""
    return a @ b


def _mv_reference(mat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """The plain form of :func:`_mv`."""
    return (mat @ vec[..., None])[..., 0]


def _inv2(a: np.ndarray) -> np.ndarray:
    """Inverse of symmetric 2 x 2 matrices ``(..., 2, 2)`` in closed form."""
    det = a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]
    out = np.empty_like(a)
    out[..., 0, 0] = a[..., 1, 1]
    out[..., 1, 1] = a[..., 0, 0]
    out[..., 0, 1] = -a[..., 0, 1]
    out[..., 1, 0] = -a[..., 1, 0]
    return out / det[..., None, None]

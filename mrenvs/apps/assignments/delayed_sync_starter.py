"""Assignment: robust output-feedback synchronization of redundant arms with delays (delayed_sync).

Write the controller of "Robust Output Feedback Synchronization of Redundant Manipulators in Task Space with
Time-varying Delays": the reference joint velocity (eqs. 7-8), the reference acceleration (eq. 12), the
delayed synchronization term (eq. 14) and the torque (eq. 13 with the robust gain ``nu``). The equations are
on the delayed_sync page of the mrenvs documentation ("The paper's controller", "The paper's case") and
in the task's docstring (``help(mrenvs.delayed_sync_v0)``). Everything else (splitting the observation,
the kinematics ``J``, ``J+``, ``N``, ``J'``, ``J+'``, ``N'``, the sub-task gradient, the regressor ``Y`` of
eq. M3, the normalisation of the torques) is done for you; the linear filter (eqs. 3-5) and the delayed
messages are computed by the environment. Grade it with::

    python -m mrenvs.apps.grade delayed_sync path/to/this_file.py

Observation of arm ``i`` (row ``obs[e, i]``, 21 values; no velocities), read by name through
``public.obs_layout`` (``public.obs_layout.get(obs, "r_f")``; :meth:`Controller.torques` does it)::

    q, x, e = x_d - x, xd (x_d), xd_dot (x_d'), xd_ddot (x_d''),
    r_f, e_f, neighbour_e (e_j(t - T_ij)), neighbour_r_f (r_fj(t - T_ij))

(``r_f``, ``e_f``: the arm's own filter output and state, eqs. 3-5; ``neighbour_*``: the
in-neighbour's message, delayed by the network.)

Public parameters (``public.params``): ``k1, k2, k3, alpha`` (filter gains, Table I),
``theta_hat`` ``(N, 9)`` (the published, wrong parameter estimates), ``link_lengths``,
``bases``, ``subtask_vector`` ``S`` (``s(q) = S . q``), ``in_neighbour``, ``torque_limit``.
The controller gains ``k4, k5, gamma, Gamma`` (Table I) are attributes of :class:`Controller`.
Every array below is batched ``(E, n, ...)``; use :func:`mv` for matrix-vector products.
"""

from __future__ import annotations

import numpy as np

from mrenvs.tasks.delayed_sync import REGRESSOR_COLUMNS, make_arm


def mv(mat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Batched matrix-vector product ``mat @ vec``: ``(..., a, b) x (..., b) -> (..., a)``."""
    return (mat @ vec[..., None])[..., 0]


class Controller:
    def __init__(self, public, agent_ids=None, num_envs: int = 1):
        p = public.params
        ids = np.arange(p.n_agents) if agent_ids is None else np.asarray(agent_ids)
        self.k1, self.k2, self.alpha = p.k1, p.k2, p.alpha
        self.k4, self.k5, self.gamma, self.Gamma = 35.0, 60.0, 3.0, 0.01  # Table I
        self.theta_hat = p.theta_hat[ids]                                 # (n, 9)
        self.arm = make_arm(self.theta_hat, p.link_lengths[ids], p.bases[ids])  # exact kinematics
        self.S = p.subtask_vector                                         # (3,)
        self.obs_layout = public.obs_layout                               # observation fields
        self.scale = public.act_high

    def reset(self, env_ids=None) -> None:
        pass  # static law: the filter runs in the environment

    def subtask_gradient(self, q: np.ndarray) -> np.ndarray:
        """``g(q) = -2 s(q) 1`` (the delayed_sync page, "The paper's case"), ``(E, n, 3)``."""
        return (-2.0 * (q @ self.S))[..., None] * np.ones(3)

    def subtask_rate(self, v: np.ndarray) -> np.ndarray:
        """``(dg/dq) v = -2 (S . v) 1`` (the delayed_sync page, "The paper's controller", eq. 10), ``(E,
        n, 3)``."""
        return (-2.0 * (v @ self.S))[..., None] * np.ones(3)

    # ---- the law: write these ---------------------------------------------------------
    def reference_velocity(self, jp: np.ndarray, null: np.ndarray, g: np.ndarray, e: np.ndarray,
                           rf: np.ndarray, xd_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(u, z)``: the task-space signal ``u`` ``(E, n, 2)`` of eq. 7 and the reference
        joint velocity ``z`` ``(E, n, 3)`` of eq. 8 (the delayed_sync page, "The paper's controller").
        ``jp`` is ``J+``, ``null`` is ``N``."""
        raise NotImplementedError("write u (eq. 7) and z (eq. 8) here")

    def reference_acceleration(self, jp: np.ndarray, jpd: np.ndarray, null: np.ndarray,
                               nd: np.ndarray, u: np.ndarray, g: np.ndarray, z: np.ndarray,
                               e: np.ndarray, rf: np.ndarray, ef: np.ndarray,
                               xd_ddot: np.ndarray) -> np.ndarray:
        """Return ``zeta`` ``(E, n, 3)``, eq. 12 (the delayed_sync page, "The paper's controller" line
        6): ``jpd`` is ``J+'`` and
        ``nd`` is ``N'``, both along ``z``; :meth:`subtask_rate` gives ``(dg/dq) z``."""
        raise NotImplementedError("write zeta (eq. 12) here")

    def sync_term(self, e: np.ndarray, rf: np.ndarray, e_nb: np.ndarray,
                  rf_nb: np.ndarray) -> np.ndarray:
        """Return ``tau_syn`` ``(E, n, 2)`` of eq. 14 (task space) from the delayed neighbour
        message ``(e_nb, rf_nb)``."""
        raise NotImplementedError("write tau_syn (eq. 14) here")

    def control(self, y: np.ndarray, jt: np.ndarray, e: np.ndarray, rf: np.ndarray,
                tau_syn: np.ndarray) -> np.ndarray:
        """Return the joint torques ``tau`` ``(E, n, 3)`` of eq. 13 with the robust gain ``nu``
        (the delayed_sync page, "The paper's controller"). ``y`` is the regressor ``Y(q, z, zeta)`` ``(E,
        n, 3, 9)`` (columns in the
        order of ``theta_hat``), ``jt`` is ``J^T`` ``(E, n, 3, 2)``."""
        raise NotImplementedError("write nu and tau (eq. 13) here")

    # ---- bookkeeping --------------------------------------------------------------------
    def torques(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        f = self.obs_layout.bind(obs)                                 # the observation, by name
        q, e, xd_dot, xd_ddot = f.q, f.e, f.xd_dot, f.xd_ddot
        rf, ef, e_nb, rf_nb = f.r_f, f.e_f, f.neighbour_e, f.neighbour_r_f
        jac = self.arm.jacobian(q)                                    # J (E, n, 2, 3)
        jt = np.swapaxes(jac, -1, -2)
        a_inv = np.linalg.inv(jac @ jt)                               # (J J^T)^-1
        jp = jt @ a_inv                                               # J+
        null = np.eye(3) - jp @ jac                                   # N
        g = self.subtask_gradient(q)
        u, z = self.reference_velocity(jp, null, g, e, rf, xd_dot)
        jd = self.arm.jacobian_dot(q, z)                              # J'(q, z)
        jdt = np.swapaxes(jd, -1, -2)
        # J+' (the delayed_sync page, "The paper's controller")
        jpd = jdt @ a_inv - jp @ (jd @ jt + jac @ jdt) @ a_inv
        nd = -(jpd @ jac + jp @ jd)                                   # N'
        zeta = self.reference_acceleration(jp, jpd, null, nd, u, g, z, e, rf, ef, xd_ddot)
        y = self.arm.regressor(q, z, zeta)[..., REGRESSOR_COLUMNS]     # Y (E, n, 3, 9), eq. M3
        tau_syn = self.sync_term(e, rf, e_nb, rf_nb)
        return self.control(y, jt, e, rf, tau_syn)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.torques(obs) / self.scale

"""Assignment: the prescribed-time H-infinity consensus controller (manipulator_consensus).

Write the command-filtered backstepping law of "Observer-Based Adaptive Prescribed-Time H-infinity Coordinated
Control for Multiple Robot Manipulators With Prescribed Performance and Input Quantization": the neighbourhood
errors (eqs. 13-14), the barrier-Lyapunov virtual control (eq. 34), the prescribed-time adaptive command
filter (eqs. 22-24) and the actual torque (eqs. 31, 37). The equations are in
the manipulator_consensus page ("The paper's controller", "The paper's case") and the task's docstring
(``help(mrenvs.manipulator_consensus_v0)``). Everything else (splitting the observation, the time-scale
ratio ``r_bar(t)``, picking the active funnel bound, the filter's initial value and its forward-Euler update,
the normalisation of the torques) is done for you. Grade it with::

    python -m mrenvs.apps.grade manipulator_consensus path/to/this_file.py

Observation of arm ``i`` (row ``obs[e, i]``; split for you into the fields of
:class:`Observation` by the names of ``public.obs_layout``): own ``q, dq`` (2 + 2),
the graph row ``a_i.`` in force (N), the pinning ``b_i``, the neighbours' ``(q_j, dq_j)``
(zeros unless ``a_ij > 0``), the leader's ``(x0, v0)`` if pinned, the environment's
leader estimate ``(x_hat_i, v_hat_i, a_hat_i)`` (eqs. 11-12: the prescribed-time
observer, or the exact leader state with ``observer="exact"``), ``t``, ``r_bar``, the
funnel ``eta_l, eta_u, eta_l', eta_u'`` and the torque applied over the last period.
The environment applies the hysteresis quantizer (eq. 6) to your torque, if enabled.

Public parameters (``public.params``): ``arm`` (the follower model: ``arm.mass_matrix(q)`` gives ``M(q)``
``(..., 2, 2)``, the only model term the law uses), ``prescribed_time`` ``T``, ``h``, ``r_max``, ``post_T``
(the time-scale function, eqs. 2-3), the funnel constants and ``torque_limit``; besides, ``public.obs_layout``
(the observation's named columns), ``public.dt`` (the control period) and ``public.step_dt`` (one env step,
the period of ``act``). The gains of the manipulator_consensus page, "The paper's case" are attributes of
:class:`Controller`.

What to write (all elementwise per joint; arrays ``(E, n, 2)`` unless said otherwise):
:meth:`Controller.errors` (eqs. 13-14), :meth:`Controller.virtual_control` (eq. 34 with the BLF of eqs. 20-21
and its guard, the manipulator_consensus page, "The paper's controller"), :meth:`Controller.filter_rates`
(eqs. 22-24, the manipulator_consensus page, "The paper's controller") and :meth:`Controller.control`
(eqs. 31 and 37, the manipulator_consensus page, "The paper's controller"). """

from __future__ import annotations

import numpy as np

from mrenvs.core.layout import Layout
from mrenvs.tasks.manipulator_consensus import NEIGHBOUR_SLOT, time_scale_ratio


class Observation:
    """The per-agent observation split into named float64 arrays (``E`` envs, ``n`` arms)."""

    def __init__(self, obs: np.ndarray, layout: Layout, n_total: int) -> None:
        obs = np.asarray(obs, dtype=np.float64)
        e, n = obs.shape[:2]
        self.q = layout.get(obs, "q")                    # (E, n, 2) own joint angles
        self.dq = layout.get(obs, "dq")                  # (E, n, 2) own joint velocities
        self.a = obs[..., layout.slice("a_row")]         # (E, n, N) graph row a_i.
        self.b = layout.get(obs, "b")                    # (E, n)    pinning b_i
        slots = obs[..., layout.slice("neighbours")].reshape(e, n, n_total, NEIGHBOUR_SLOT.width)
        self.nq = NEIGHBOUR_SLOT.get(slots, "q")         # (E, n, N, 2) neighbours' q_j
        self.ndq = NEIGHBOUR_SLOT.get(slots, "dq")       # (E, n, N, 2) neighbours' dq_j
        self.x0 = layout.get(obs, "x0")                  # (E, n, 2), zeros unless pinned
        self.v0 = layout.get(obs, "v0")
        self.x_hat = layout.get(obs, "x_hat")            # (E, n, 2) the leader estimate
        self.v_hat = layout.get(obs, "v_hat")
        self.a_hat = layout.get(obs, "a_hat")
        self.t = layout.get(obs, "t")                    # (E, n)
        self.eta_l, self.eta_u = layout.get(obs, "eta_l"), layout.get(obs, "eta_u")      # (E, n)
        self.deta_l, self.deta_u = layout.get(obs, "deta_l"), layout.get(obs, "deta_u")  # (E, n)
        self.weight = self.a.sum(-1) + self.b            # (E, n)  d_i + b_i
        self.finite = np.isfinite(obs).all(-1)           # (E, n)


class Controller:
    def __init__(self, public, agent_ids=None, num_envs: int = 1):
        p = public.params
        n = p.n_agents if agent_ids is None else len(np.asarray(agent_ids))
        self.layout, self.n_total, self.arm = public.obs_layout, p.n_agents, p.arm
        self.T, self.h, self.r_max = float(p.prescribed_time), float(p.h), float(p.r_max)
        self.hold = p.post_T == "hold"
        # gains (the manipulator_consensus page, "The paper's case")
        self.kappa = (10.0, 3.0, 3.0, 10.0)   # kappa1..kappa4
        self.c = (2.0, 2.0, 2.0, 2.0)         # c1..c4
        self.p0, self.partial2, self.gamma, self.sigma = 1.0, 1.0, 1.0, 0.1
        # BLF guard: s >= floor * eta^2 (the manipulator_consensus page, "The paper's controller")
        self.floor = 1e-3
        self.dt = float(public.step_dt)      # act() runs once per env step
        self.scale = public.act_high          # torque limit (N m)
        self.beta_d = np.zeros((num_envs, n, 2))   # command-filter state
        self.theta = np.zeros((num_envs, n, 2))    # adaptive filter gain theta_hat
        self.fresh = np.ones(num_envs, dtype=bool)

    def reset(self, env_ids=None) -> None:
        rows = slice(None) if env_ids is None else np.asarray(env_ids)
        self.fresh[rows] = True
        self.theta[rows] = 0.0

    def ratio(self, t: np.ndarray) -> np.ndarray:
        """``r_bar(t)`` of eqs. 2-3 (the manipulator_consensus page, "Departures from the paper"), ``(E,
        n)``."""
        return time_scale_ratio(t, self.T, self.h, self.r_max, self.hold)

    # ---- the law: write these ---------------------------------------------
    def errors(self, o: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(e_x, e_v)``, the neighbourhood errors of eqs. 13-14 (the manipulator_consensus page,
        "The paper's controller").

        Use ``o.a`` (``a_ij``), ``o.b``, ``o.q``, ``o.dq``, ``o.nq``, ``o.ndq``, ``o.x0``, ``o.v0``.
        """
        raise NotImplementedError("write eqs. 13-14 (e_x, e_v) here")

    def virtual_control(self, ex: np.ndarray, eta: np.ndarray, deta: np.ndarray,
                        r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(beta, Lambda)``: the virtual control of eq. 34 and ``Lambda`` of the BLF.

        ``eta``, ``deta`` are the active funnel bound and its rate (already picked by the
        sign of ``e_x``), ``r`` the time-scale ratio ``(E, n, 1)``. Guard
        ``s = eta^2 - e_x^2`` from below by ``self.floor * eta^2`` (the manipulator_consensus page, "The
        paper's controller").
        """
        raise NotImplementedError("write Lambda (eqs. 20-21) and beta (eq. 34) here")

    def filter_rates(self, beta_e: np.ndarray, theta: np.ndarray,
                     r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(beta_d', theta_hat')`` of the command filter, eqs. 22-24
        (the manipulator_consensus page, "The paper's controller").

        ``beta_e = beta - beta_d``; ``theta`` is ``theta_hat``.
        """
        raise NotImplementedError("write eqs. 22-24 (beta_d', theta_hat') here")

    def control(self, o: Observation, ex: np.ndarray, ev: np.ndarray, lam: np.ndarray,
                dbeta_d: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Return the physical torques ``u`` (N m), ``(E, n, 2)``: eqs. 31 and 37
        (the manipulator_consensus page, "The paper's controller").

        Use ``self.beta_d``, ``o.weight`` (``d_i + b_i``), ``o.a_hat`` and
        ``self.arm.mass_matrix(o.q)``.
        """
        raise NotImplementedError("write z (eq. 31) and u (eq. 37) here")

    # ---- bookkeeping ------------------------------------------------------
    def torque(self, obs: np.ndarray) -> np.ndarray:
        o = Observation(obs, self.layout, self.n_total)
        r = self.ratio(o.t)[..., None]
        ex, ev = self.errors(o)
        pos = ex > 0  # active branch of the asymmetric funnel (eq. 20)
        eta = np.where(pos, o.eta_u[..., None], o.eta_l[..., None])
        deta = np.where(pos, o.deta_u[..., None], o.deta_l[..., None])
        beta, lam = self.virtual_control(ex, eta, deta, r)
        fresh = self.fresh[:, None, None]  # beta_d(0) = beta(0), theta_hat(0) = 0
        self.beta_d = np.where(fresh, beta, self.beta_d)
        self.theta = np.where(fresh, 0.0, self.theta)
        self.fresh[:] = False
        dbeta_d, dtheta = self.filter_rates(beta - self.beta_d, self.theta, r)
        u = self.control(o, ex, ev, lam, dbeta_d, r)
        # forward Euler over one env step (the manipulator_consensus page, "The paper's controller")
        keep = o.finite[..., None]
        self.beta_d = np.where(keep, self.beta_d + self.dt * dbeta_d, self.beta_d)
        self.theta = np.where(keep, self.theta + self.dt * dtheta, self.theta)
        return np.where(keep, u, 0.0)

    def act(self, obs: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return self.torque(obs) / self.scale

"""Assignment: the fixed-time adaptive event-triggered tracking controller (dislodging).

Write the control law of "Fixed-Time Adaptive Event-Triggered Guaranteed Performance Tracking Control of
Nonholonomic Mobile Robots under Asymmetric State Constraints": the asymmetric barrier terms (eq. 29), the
virtual controls (eqs. 32-33), the intermediate controls (eqs. 59-60), the event-triggered control law (eq.
36) and the adaptive laws (eqs. 44-45). The equations are on the dislodging page of the mrenvs
documentation ("The paper's controller", "The paper's cases") and in the task's docstring
(``help(mrenvs.dislodging_v0)``). Everything
else (splitting the observation, the transformation ``l(t)`` of eq. 16, the active barrier level and the
numerical guards of the dislodging page, "Departures from the paper", the backward-difference ``alpha'``,
the regressors ``Gamma``, the Euler sub-steps of the adaptive law with the projection ``Phi_4 >= 0``, the
trigger rule that decides when a new torque is transmitted, the wheel mapping of eq. 61 with the wheel clip
and the normalisation) is done for you. Grade it with::

    python -m mrenvs.apps.grade dislodging path/to/this_file.py

Observation of the pursuer (23 values), read by name through ``public.obs_layout``
(``self.obs_layout.get(obs, "e_v")``); the fields the law uses::

    t   e_v   e_omega   z (2: z_v, z_w)   sin_theta   cos_theta   v   omega   v_d

(``e_v, e_omega`` distance and bearing to the enemy, ``z = (e_v - 1, e_w)`` the tracking
errors of eq. 11, ``theta`` the auxiliary angle of eq. 28, ``v, omega`` the robot's
velocities, ``v_d`` the enemy's speed; the rest: funnel envelopes, applied torques,
headings, relative position.) Every channel ``i`` is a column of a ``(E, 2)`` array,
``(v, w)``.

Public parameters (``public.params``): ``example`` (1 or 2: which gain table, Tables 3 /
6), ``torque_limit`` (per wheel, N m), ``channel_bound``. The gains are in
``self.G`` (:class:`mrenvs.tasks.dislodging_gains.DislodgingGains`): ``xi``, ``k1``, ``k2``, ``f``,
``eta``, ``kappa`` (= ``h_i``), ``K_v``, ``K_w``, ``chi``, ``Q``, ``lam_up``, ``lam_lo``,
``vartheta``, ``sigma``, ``g``; ``self.gbar`` is ``2 g`` (a choice), ``self.p_exp`` is
``2 xi - 1``; :func:`sig` is ``sign(s) |s|^p``.
"""

from __future__ import annotations

import numpy as np

from mrenvs.network.triggers import RelativeThresholdTrigger
from mrenvs.tasks.dislodging import ENEMY, PURSUER, channel_action
from mrenvs.tasks.dislodging_gains import GAINS, sig, transformation
from mrenvs.tasks.dislodging_scenario import nominal_enemy_velocity

__all__ = ["Controller", "sig", "transformation"]


class Controller:
    def __init__(self, public, agent_ids=None, num_envs: int = 1):
        p = public.params
        agents = list(public.agents)
        ids = np.arange(len(agents)) if agent_ids is None else np.asarray(agent_ids)
        roles = [agents[k] for k in ids]
        self.pursuer_index = roles.index(PURSUER) if PURSUER in roles else None
        self.enemy_index = roles.index(ENEMY) if ENEMY in roles else None
        self.example = p.example
        self.obs_layout = public.obs_layout
        self.dt = public.step_dt
        G = self.G = GAINS[p.example]
        a = np.asarray
        self.p_exp = 2 * G.xi - 1
        self.k1, self.k2, self.f, self.eta = a(G.k1, float), a(G.k2, float), a(G.f, float), a(G.eta, float)
        self.kappa = a(G.kappa, float)
        self.K = np.stack([a(G.K_v, float), a(G.K_w, float)])    # (2, 4), diagonal of K_i
        self.lam_up, self.lam_lo = a(G.lam_up, float), a(G.lam_lo, float)
        self.vartheta, self.sigma, self.g = a(G.vartheta, float), a(G.sigma, float), a(G.g, float)
        self.gbar = 2.0 * self.g
        self.eps = 1e-6
        self.n_sub = 10                                           # Euler sub-steps of eqs. 44-45
        self.torque_limit = p.torque_limit
        self.scale = public.act_high
        self.enemy_low, self.enemy_high = p.enemy_act_low, p.enemy_act_high
        self.trigger = RelativeThresholdTrigger(num_envs, self.sigma, self.g)
        self.Phi = np.zeros((num_envs, 2, 4))                     # adaptive estimates Phi_hat_i
        self.alpha_prev = np.full((num_envs, 2), np.nan)

    def reset(self, env_ids=None) -> None:
        rows = slice(None) if env_ids is None else np.asarray(env_ids)
        self.Phi[rows] = 0.0
        self.alpha_prev[rows] = np.nan
        self.trigger.reset(rows)

    # ---- the law: write these ---------------------------------------------------------
    def barrier_terms(self, s1: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(Psi, sbar)``, both ``(E, 2)``: the barrier feedback ``Psi_i`` and
        ``sbar_i`` (eq. 29), from ``s_1i = l_i z_i`` and the active level ``lam_i*``
        (the dislodging page, "The paper's controller")."""
        raise NotImplementedError("write D_i, Psi_i and sbar_i (eq. 29) here")

    def virtual_control(self, Psi: np.ndarray, l: np.ndarray, rho: np.ndarray, z: np.ndarray,
                        e_v: np.ndarray, e_w: np.ndarray, cos_ew: np.ndarray, sth: np.ndarray,
                        cth: np.ndarray, v: np.ndarray, v_d: np.ndarray) -> np.ndarray:
        """Return ``alpha = (alpha_v, alpha_w)`` ``(E, 2)``: eqs. 32-33 (the dislodging page, "The
        paper's controller").

        ``l`` is ``l(t)`` and ``rho`` is ``l'/l`` (``(E,)``); ``e_v`` and ``cos_ew`` are already
        guarded away from 0 (the dislodging page, "Departures from the paper"); use ``e_w`` itself in
        ``sin e_w``.
        """
        raise NotImplementedError("write alpha_v (eq. 32) and alpha_w (eq. 33) here")

    def intermediate_control(self, s2: np.ndarray, Gamma: np.ndarray, sbar: np.ndarray,
                             l: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Return ``ubar`` ``(E, 2)``: eqs. 59-60 (the dislodging page, "The paper's controller"), with
        ``self.Phi`` ``(E, 2, 4)``.

        ``Gamma`` ``(E, 2, 4)`` are the regressors, ``c = (cos e_w, 1)`` ``(E, 2)``, ``l`` ``(E, 1)``.
        """
        raise NotImplementedError("write ubar_v, ubar_w (eqs. 59-60) here")

    def control_law(self, ubar: np.ndarray, s2: np.ndarray) -> np.ndarray:
        """Return the control law ``Omega`` ``(E, 2)`` of eq. 36 (the dislodging page, "The paper's
        controller"), channel torques in N m."""
        raise NotImplementedError("write Omega_i (eq. 36) here")

    def adaptation_rate(self, Gamma: np.ndarray, s2: np.ndarray, Phi: np.ndarray) -> np.ndarray:
        """Return ``Phi_hat'`` ``(E, 2, 4)``: the adaptive laws of eqs. 44-45 (the dislodging page, "The
        paper's controller")."""
        raise NotImplementedError("write Phi_hat_i' (eqs. 44-45) here")

    # ---- bookkeeping --------------------------------------------------------------------
    def control(self, obs: np.ndarray) -> np.ndarray:
        """``Omega`` ``(E, 2)`` at this sample; advances ``Phi_hat`` and ``alpha^-``."""
        L = self.obs_layout
        t, e_v, e_w = L.get(obs, "t"), L.get(obs, "e_v"), L.get(obs, "e_omega")
        z, sth, cth = L.get(obs, "z"), L.get(obs, "sin_theta"), L.get(obs, "cos_theta")
        v, w, v_d = L.get(obs, "v"), L.get(obs, "omega"), L.get(obs, "v_d")
        l, rho = transformation(t, self.G.chi, self.G.Q)             # eq. 16
        s1 = l[:, None] * z                                           # eq. 25
        lam = np.where(s1 >= 0, self.lam_up, self.lam_lo)             # eq. 27, active level
        bound = (1 - self.eps) * lam
        # guard, the dislodging page, "Departures from the paper"
        s1 = np.clip(s1, -bound, bound)
        Psi, sbar = self.barrier_terms(s1, lam)
        cos_ew = np.cos(e_w)
        alpha = self.virtual_control(Psi, l, rho, z, np.maximum(e_v, self.eps), e_w,
                                     np.maximum(cos_ew, self.eps), sth, cth, v, v_d)
        # the dislodging page, "The paper's controller"
        alpha_dot = np.nan_to_num((alpha - self.alpha_prev) / self.dt, nan=0.0)
        self.alpha_prev = alpha
        s2 = np.stack([v, w], axis=-1) - alpha                        # eq. 26
        Gamma = np.stack([np.stack([w**2, -v, -w, -alpha_dot[:, 0]], -1),
                          np.stack([-w * v, -v, -w, -alpha_dot[:, 1]], -1)], axis=1)  # eqs. 40-41
        c = np.stack([cos_ew, np.ones_like(cos_ew)], axis=-1)
        ubar = self.intermediate_control(s2, Gamma, sbar, l[:, None], c)
        Omega = self.control_law(ubar, s2)
        # explicit Euler sub-steps, Gamma and s2 frozen (the dislodging page, "The paper's controller")
        h = self.dt / self.n_sub
        for _ in range(self.n_sub):
            P = self.Phi + h * self.adaptation_rate(Gamma, s2, self.Phi)
            # projection (the dislodging page, "The paper's controller")
            P[..., 3] = np.maximum(P[..., 3], 0.0)
            self.Phi = P
        return Omega

    def send(self, channels: np.ndarray) -> np.ndarray:
        """Held channel torques -> normalised action; out-of-box commands as their wheel-clipped
        equivalent (eq. 61, the dislodging page, "Departures from the paper")."""
        return channel_action(channels, self.scale, self.torque_limit)

    def pursuer_action(self, obs: np.ndarray) -> np.ndarray:
        t = self.obs_layout.get(obs, "t")
        first = t <= 0.5 * self.dt  # a new episode: start afresh
        if first.any():
            self.reset(np.flatnonzero(first))
        with np.errstate(over="ignore", invalid="ignore"):
            omega = self.control(obs)
        held = self.trigger.step(omega, t)  # event trigger (eq. 36): transmit or hold
        return self.send(held)

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        out = np.zeros(obs.shape[:2] + (2,))
        if self.pursuer_index is not None:
            out[:, self.pursuer_index] = self.pursuer_action(obs[:, self.pursuer_index])
        if self.enemy_index is not None:  # enemy="agent": a passive enemy on the example's path
            t = self.obs_layout.get(obs[:, self.enemy_index], "t")
            v_d, w_d = nominal_enemy_velocity(self.example, t)
            a = 2 * (np.stack([v_d, w_d], -1) - self.enemy_low) / (self.enemy_high - self.enemy_low) - 1
            out[:, self.enemy_index] = np.clip(a, -1, 1)
        return out

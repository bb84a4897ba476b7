"""The paper's fixed-time adaptive event-triggered controller for the dislodging task
(docs/tasks/dislodging.md, "The paper's controller").

Per control sample ``t_k`` (docs/tasks/dislodging.md, "The paper's controller"), for each channel
``i in {v, w}``:

* transformation and ABLF (eqs. 16, 25-29; ``l`` and the barrier levels reconstructed):
  ``l_i = 1/((1 - 1/Q) e^{-chi t} + 1/Q)``,
  ``s_1i = l_i z_i``, barrier level ``lam*`` = ``lam_up`` if ``s_1i >= 0`` else ``lam_lo``,
  ``D_i = lam*^2 - s_1i^2``, ``Psi_i = k1 s^3/D + k2 sig^{2 xi - 1}(s) D^{1 - xi}``
  (``sig`` the sign-preserving power, reconstructed),
  ``sbar_i = s_1i / D_i``;
* virtual controls (eqs. 32-33, reconstructed)::

      alpha_v = [f_v/l_v Psi_v + l_v'/l_v z_v + v_d cos theta] / cos e_w
      alpha_w = f_w/l_w Psi_w + l_w'/l_w z_w + v/e_v sin e_w - v_d/e_v sin theta

* velocity errors and intermediate controls (eqs. 26, 40-41, 59-60):
  ``s_2i = (v, w) - alpha_i``, ``Gamma_v = [w^2, -v, -w, -alpha_v']``,
  ``Gamma_w = [-w v, -v, -w, -alpha_w']``,
  ``ubar_i = -eta s_2i^3 - eta sig^{2 xi - 1}(s_2i) - Gamma_i^T Phi_i + sbar_i l_i c_i``;
* control law and event trigger (eq. 36; trigger error reconstructed, ``gbar = 2 g`` chosen):
  ``Omega_i = -(1 + sigma_i)[ubar_i tanh(s_2i ubar_i / vartheta_i) + gbar_i tanh(s_2i gbar_i / vartheta_i)]``,
  transmitted when ``|Omega_i - u_i| >= sigma_i |u_i| + g_i`` (first sample always);
* adaptive laws (eqs. 44-45, the derivative restored):
  ``Phi_i' = K_i (Gamma_i s_2i - kappa_i Phi_i - h_i Phi_i^3)``, explicit Euler sub-steps with frozen
  ``Gamma, s_2``, projection ``Phi_i4 >= 0`` (docs/tasks/dislodging.md, "The paper's controller" choice);
* wheel torques (eq. 61, reconstructed): ``u1 = (u_v + u_w)/2``, ``u2 = (u_v - u_w)/2``, clipped by the
  actuator at the per-wheel limit (docs/tasks/dislodging.md, "Departures from the paper"). A held command
  outside the action box is sent as its wheel-clipped equivalent ``(u1c + u2c, u1c - u2c)`` (same applied
  torques, inside the box).

The expert reads only its observation, by the names of ``public.obs_layout``
(``t, e_v, e_omega, z, sin/cos_theta, v, omega, v_d``), and ``public.params`` (torque limit, channel bound).
Options (docs/tasks/dislodging.md, "The paper's controller"): ``alpha_dot`` ("backward_difference" | "zero"),
``project_phi4`` (True), ``event_triggered`` (True; False is the time-triggered baseline), ``gains`` (1 | 2 |
None = the env's example), ``gbar_factor`` (2), ``adapt_substeps`` (10), ``wheel_clip`` (True). In the
two-player mode the ``enemy`` row gets the example's own generator velocities (a passive enemy).

:class:`EventTriggerWrapper` applies the paper's threshold rule to any policy's command, so a
learned policy can be compared at equal communication.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from mrenvs.faces.parallel import PublicInfo
from mrenvs.network.triggers import RelativeThresholdTrigger
from mrenvs.robots.kernels import kernel_backend
from mrenvs.tasks.dislodging import ENEMY, PURSUER, channel_action
from mrenvs.tasks.dislodging_gains import GAINS, sig, transformation
from mrenvs.tasks.dislodging_scenario import nominal_enemy_velocity


class DislodgingExpert:
    """Batched expert: ``act(obs (E, n, 23)) -> normalised actions (E, n, 2)``."""

    def __init__(self, public: PublicInfo, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                 alpha_dot: str = "backward_difference", project_phi4: bool = True,
                 event_triggered: bool = True, gains: int | None = None, gbar_factor: float = 2.0,
                 adapt_substeps: int = 10, wheel_clip: bool = True, eps: float = 1e-6) -> None:
        if alpha_dot not in ("backward_difference", "zero"):
            raise ValueError(f"alpha_dot must be 'backward_difference' or 'zero', got {alpha_dot!r}")
        p = public.params
        gains = p.example if gains is None else gains
        if gains not in GAINS:
            raise ValueError(f"gains must be 1 or 2 (Table 3 / Table 6), got {gains!r}")
        if not isinstance(adapt_substeps, int) or adapt_substeps < 1:
            raise ValueError(f"adapt_substeps must be an integer >= 1, got {adapt_substeps!r}")
        if not gbar_factor > 1:
            raise ValueError("gbar_factor must be > 1 (gbar > g / (1 - sigma))")
        self.public = public
        self.obs_layout = public.obs_layout
        self.example = p.example
        agents = list(public.agents)
        ids = np.arange(len(agents)) if agent_ids is None else np.asarray(agent_ids)
        self.roles = [agents[k] for k in ids]
        self.pursuer_index = self.roles.index(PURSUER) if PURSUER in self.roles else None
        self.enemy_index = self.roles.index(ENEMY) if ENEMY in self.roles else None
        self.num_envs = num_envs
        self.dt = public.step_dt  # the expert's sample: one env step
        self.alpha_dot = alpha_dot
        self.project_phi4 = project_phi4
        self.event_triggered = event_triggered
        self.wheel_clip = wheel_clip
        self.eps = eps
        self.n_sub = adapt_substeps
        G = GAINS[gains]
        self.G = G
        a = np.asarray
        self.p_exp = 2 * G.xi - 1
        self.k1, self.k2, self.f, self.eta = a(G.k1, float), a(G.k2, float), a(G.f, float), a(G.eta, float)
        self.kappa = a(G.kappa, float)
        self.K = np.stack([a(G.K_v, float), a(G.K_w, float)])            # (2, 4)
        self.lam_up, self.lam_lo = a(G.lam_up, float), a(G.lam_lo, float)
        self.vartheta, self.sigma, self.g = a(G.vartheta, float), a(G.sigma, float), a(G.g, float)
        self.gbar = gbar_factor * self.g
        self.torque_limit = p.torque_limit
        self.scale = public.act_high
        self.enemy_low, self.enemy_high = p.enemy_act_low, p.enemy_act_high
        e = num_envs
        self.trigger = RelativeThresholdTrigger(e, self.sigma, self.g, always=not event_triggered)
        # Phi_hat and alpha^- as planes, one contiguous row of the batch per channel (and
        # entry): the law runs on whole rows (:meth:`control`); ``Phi``, ``alpha_prev`` are
        # their (E, 2, 4) / (E, 2) views
        self._Phi = np.zeros((2, 4, e))
        self._alpha_prev = np.full((2, e), np.nan)
        # the constants of the law as columns over those planes
        col = self._columns = {name: np.asarray(value, float)[:, None] for name, value in (
            ("k1", self.k1), ("k2", self.k2), ("f", self.f), ("eta", self.eta), ("lam_up", self.lam_up),
            ("lam_lo", self.lam_lo), ("vartheta", self.vartheta), ("gbar", self.gbar),
            ("neg_sigma1", -(1 + self.sigma)))}
        col["kappa"] = self.kappa[:, None, None]
        col["hK"] = (self.dt / self.n_sub * self.K)[:, :, None]  # = h K of eqs. 44-45
        L = self.obs_layout
        self._obs_rows = {name: L.slice(name) for name in ("t", "e_v", "e_omega", "z", "sin_theta",
                                                           "cos_theta", "v", "omega", "v_d")}
        self.held = np.zeros((e, 2))
        self.omega = np.zeros((e, 2))
        self._barrier_clipped = np.zeros((2, e), dtype=bool)
        #: ``"numba"``: :meth:`pursuer_action` runs the compiled law
        #: (:mod:`baselines.dislodging_kernels`, equal to :meth:`control` to rounding)
        self.backend = kernel_backend()

    Phi = property(lambda self: self._Phi.transpose(2, 0, 1),
                   lambda self, value: self._Phi.__setitem__(..., np.moveaxis(value, 0, -1)),
                   doc="The adaptive estimates ``Phi_hat_i`` ``(E, 2, 4)`` (a view of the planes).")
    alpha_prev = property(lambda self: self._alpha_prev.T,
                          lambda self, value: self._alpha_prev.__setitem__(..., np.transpose(value)),
                          doc="The virtual controls of the previous sample ``(E, 2)`` (NaN: none).")

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Zero ``Phi_hat``; forget ``alpha^-`` and the held inputs (docs/tasks/dislodging.md, "The paper's
        controller")."""
        rows = slice(None) if env_ids is None else np.asarray(env_ids)
        self.Phi[rows] = 0.0
        self.alpha_prev[rows] = np.nan
        self.held[rows] = 0.0
        self.omega[rows] = 0.0
        self.trigger.reset(rows)

    # ---- the law ------------------------------------------------------------------------
    def control(self, obs: np.ndarray) -> np.ndarray:
        """The continuous law ``Omega (E, 2)`` at this sample; advances ``Phi_hat`` and ``alpha^-``.

        :meth:`reference_control`'s arithmetic, operation for operation, on planes: one
        contiguous row of the batch per channel (and ``Phi`` entry), the gains as columns. Two
        kinds of operations differ: cubes are products (``x * x * x``; NumPy's ``x**3`` calls
        ``pow``, ~50x slower for a negative ``x``) and ``Gamma^T Phi`` is summed left to right.
        The results agree with the reference to ~1e-15 relative (tests/test_fast_paths.py)."""
        c, rows = self._columns, self._obs_rows
        o = obs.T  # (23, E): a field's rows
        t, e_v, e_w = o[rows["t"]][0], o[rows["e_v"]][0], o[rows["e_omega"]][0]
        z, sth, cth = o[rows["z"]], o[rows["sin_theta"]][0], o[rows["cos_theta"]][0]
        v, w, v_d = o[rows["v"]][0], o[rows["omega"]][0], o[rows["v_d"]][0]
        G = self.G
        l, rho = transformation(t, G.chi, G.Q)
        s1 = l * z                                                          # eq. 25, (2, E)
        lam = np.where(s1 >= 0, c["lam_up"], c["lam_lo"])                   # eq. 27
        bound = (1 - self.eps) * lam
        self._barrier_clipped = np.abs(s1) > bound
        s1 = np.clip(s1, -bound, bound)  # docs/tasks/dislodging.md, "Departures from the paper"
        D = lam**2 - s1**2
        Psi = c["k1"] * (s1 * s1 * s1) / D + c["k2"] * sig(s1, self.p_exp) * D ** (1 - G.xi)
        sbar = s1 / D                                                       # eq. 29
        cos_ew = np.cos(e_w)
        ce = np.maximum(cos_ew, self.eps)  # docs/tasks/dislodging.md, "Departures from the paper"
        ev = np.maximum(e_v, self.eps)     # docs/tasks/dislodging.md, "Departures from the paper"
        f_l = c["f"] / l                                                    # (2, E)
        alpha = np.empty((2, len(t)))
        np.divide(f_l[0] * Psi[0] + rho * z[0] + v_d * cth, ce, out=alpha[0])        # eq. 32
        alpha[1] = f_l[1] * Psi[1] + rho * z[1] + v / ev * np.sin(e_w) - v_d / ev * sth  # eq. 33
        if self.alpha_dot == "zero":
            alpha_dot = np.zeros_like(alpha)
        else:
            alpha_dot = np.nan_to_num((alpha - self._alpha_prev) / self.dt, nan=0.0)
        self._alpha_prev = alpha
        s2 = np.stack([v, w]) - alpha                                        # eq. 26
        Gamma = np.empty((2, 4, len(t)))                                     # (2, 4, E)
        Gamma[0, 0] = w**2
        Gamma[1, 0] = -w * v
        Gamma[:, 1], Gamma[:, 2] = -v, -w
        np.negative(alpha_dot, out=Gamma[:, 3])
        Phi = self._Phi
        gp = Gamma * Phi
        gamma_phi = ((gp[:, 0] + gp[:, 1]) + gp[:, 2]) + gp[:, 3]
        lc = sbar * l
        lc[0] *= cos_ew
        ubar = (-c["eta"] * (s2 * s2 * s2) - c["eta"] * sig(s2, self.p_exp) - gamma_phi + lc)  # eqs. 59-60
        vt, gbar = c["vartheta"], c["gbar"]
        Omega = c["neg_sigma1"] * (ubar * np.tanh(s2 * ubar / vt) + gbar * np.tanh(s2 * gbar / vt))  # eq. 36
        # adaptive laws (44-45), Euler sub-steps with frozen Gamma, s2, in place:
        # P <- P + h K (drive - kappa P - kappa P^3)
        drive = Gamma * s2[:, None]
        kap, hK = c["kappa"], c["hK"]
        a, b = np.empty_like(Phi), np.empty_like(Phi)
        for _ in range(self.n_sub):
            np.multiply(kap, Phi, out=a)
            np.subtract(drive, a, out=a)
            np.multiply(Phi, Phi, out=b)
            b *= Phi
            b *= kap
            a -= b
            a *= hK
            Phi += a
            if self.project_phi4:
                np.maximum(Phi[:, 3], 0.0, out=Phi[:, 3])
        return Omega.T

    barrier_clipped = property(lambda self: self._barrier_clipped.T,
                               lambda self, value: setattr(self, "_barrier_clipped", np.transpose(value)),
                               doc="Where ``s_1i`` was clipped inside the barrier at the last sample "
                                   "``(E, 2)``.")

    def reference_control(self, obs: np.ndarray) -> np.ndarray:
        """:meth:`control` written plainly over ``(E, 2)`` and ``(E, 2, 4)`` arrays: the
        reference the fast path is tested against (tests/test_fast_paths.py)."""
        Phi = np.ascontiguousarray(self.Phi)  # (the layout these lines were written for)
        L = self.obs_layout
        t, e_v, e_w = L.get(obs, "t"), L.get(obs, "e_v"), L.get(obs, "e_omega")
        z, sth, cth = L.get(obs, "z"), L.get(obs, "sin_theta"), L.get(obs, "cos_theta")
        v, w, v_d = L.get(obs, "v"), L.get(obs, "omega"), L.get(obs, "v_d")
        G = self.G
        l, rho = transformation(t, G.chi, G.Q)
        l, rho = l[:, None], rho[:, None]
        s1 = l * z                                                          # eq. 25
        q = s1 >= 0                                                         # eq. 27
        lam = np.where(q, self.lam_up, self.lam_lo)
        bound = (1 - self.eps) * lam
        self.barrier_clipped = np.abs(s1) > bound
        # docs/tasks/dislodging.md, "Departures from the paper"
        s1 = np.clip(s1, -bound, bound)
        D = lam**2 - s1**2
        Psi = self.k1 * s1**3 / D + self.k2 * sig(s1, self.p_exp) * D ** (1 - G.xi)
        sbar = s1 / D                                                       # eq. 29
        cos_ew = np.cos(e_w)
        # docs/tasks/dislodging.md, "Departures from the paper"
        ce = np.maximum(cos_ew, self.eps)
        # docs/tasks/dislodging.md, "Departures from the paper"
        ev = np.maximum(e_v, self.eps)
        alpha_v = (self.f[0] / l[:, 0] * Psi[:, 0] + rho[:, 0] * z[:, 0] + v_d * cth) / ce  # eq. 32
        alpha_w = (self.f[1] / l[:, 0] * Psi[:, 1] + rho[:, 0] * z[:, 1]
                   + v / ev * np.sin(e_w) - v_d / ev * sth)                 # eq. 33
        alpha = np.stack([alpha_v, alpha_w], axis=-1)
        if self.alpha_dot == "zero":
            alpha_dot = np.zeros_like(alpha)
        else:
            alpha_dot = np.nan_to_num((alpha - self.alpha_prev) / self.dt, nan=0.0)
        self.alpha_prev = alpha
        s2 = np.stack([v, w], axis=-1) - alpha                               # eq. 26
        Gamma = np.stack([np.stack([w**2, -v, -w, -alpha_dot[:, 0]], -1),
                          np.stack([-w * v, -v, -w, -alpha_dot[:, 1]], -1)], axis=1)  # (E, 2, 4)
        c = np.stack([cos_ew, np.ones_like(cos_ew)], axis=-1)
        ubar = (-self.eta * s2**3 - self.eta * sig(s2, self.p_exp)
                - np.einsum("eij,eij->ei", Gamma, Phi) + sbar * l * c)  # eqs. 59-60
        Omega = -(1 + self.sigma) * (ubar * np.tanh(s2 * ubar / self.vartheta)
                                     + self.gbar * np.tanh(s2 * self.gbar / self.vartheta))  # eq. 36
        # adaptive laws (44-45), Euler sub-steps with frozen Gamma, s2
        h = self.dt / self.n_sub
        drive = Gamma * s2[..., None]
        kap = self.kappa[None, :, None]
        for _ in range(self.n_sub):
            P = Phi
            P = P + h * self.K * (drive - kap * P - kap * P**3)
            if self.project_phi4:
                P[..., 3] = np.maximum(P[..., 3], 0.0)
            Phi = P
        self.Phi = Phi
        return Omega

    def pursuer_action(self, obs: np.ndarray) -> np.ndarray:
        """Normalised channel torques of the pursuer from its observations ``(E, 23)``."""
        obs = np.asarray(obs, dtype=np.float64)
        t = self.obs_layout.get(obs, "t")
        first = t <= 0.5 * self.dt
        if first.any():
            self.reset(np.flatnonzero(first))
        if self.backend == "numba":
            from .dislodging_kernels import control  # imports numba

            self.omega = control(self, obs)
        else:
            with np.errstate(over="ignore", invalid="ignore"):  # divergence shows up as non-finite
                self.omega = self.control(obs)
        self.held = self.trigger.step(self.omega, t).copy()
        return self.send(self.held)

    def send(self, channels: np.ndarray) -> np.ndarray:
        """Held channel torques -> (wheel-clipped) normalised action (docs/tasks/dislodging.md, "Departures
        from the paper", eq. 61)."""
        return channel_action(channels, self.scale, self.torque_limit if self.wheel_clip else None)

    def enemy_action(self, obs: np.ndarray) -> np.ndarray:
        """The passive enemy: the example's generator velocities, in the shared action units."""
        v_d, w_d = nominal_enemy_velocity(self.example, self.obs_layout.get(obs, "t"))
        a = 2 * (np.stack([v_d, w_d], -1) - self.enemy_low) / (self.enemy_high - self.enemy_low) - 1
        return np.clip(a, -1, 1)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions for observations ``(E, n, 23)`` of the agents ``agent_ids``."""
        obs = np.asarray(obs, dtype=np.float64)
        out = np.zeros(obs.shape[:2] + (2,))
        if self.pursuer_index is not None:
            out[:, self.pursuer_index] = self.pursuer_action(obs[:, self.pursuer_index])
        if self.enemy_index is not None:
            out[:, self.enemy_index] = self.enemy_action(obs[:, self.enemy_index])
        return out


class TimeTriggeredExpert(DislodgingExpert):
    """The same controller transmitting at every sample (the communication baseline)."""

    def __init__(self, public: PublicInfo, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                 **options: Any) -> None:
        options["event_triggered"] = False
        super().__init__(public, agent_ids=agent_ids, num_envs=num_envs, **options)


class EventTriggerWrapper:
    """Apply the paper's threshold rule (eq. 36, trigger error reconstructed) to any policy's pursuer command.

    ``policy`` maps observations ``(E, n, 23)`` to normalised actions ``(E, n, 2)`` (an object
    with ``act`` or a callable). The pursuer's command is converted to channel torques (N·m),
    passed through :class:`~mrenvs.network.triggers.RelativeThresholdTrigger` with the paper's
    ``sigma_i, g_i`` (Table 3 / 6 or given), and the held value is sent. ``trigger.count`` holds
    the transmissions. Rows whose observation time is 0 start afresh (first sample transmits).
    """

    def __init__(self, policy: Any, public: PublicInfo, num_envs: int = 1,
                 agent_ids: np.ndarray | None = None, sigma: Any = None, g: Any = None) -> None:
        p = public.params
        G = GAINS[p.example]
        self.policy = policy
        self.act_fn: Callable[[np.ndarray], np.ndarray] = getattr(policy, "act", policy)
        self.scale = public.act_high
        self.dt = public.step_dt
        self.obs_layout = public.obs_layout
        agents = list(public.agents)
        ids = np.arange(len(agents)) if agent_ids is None else np.asarray(agent_ids)
        roles = [agents[k] for k in ids]
        self.pursuer = roles.index(PURSUER) if PURSUER in roles else None
        self.trigger = RelativeThresholdTrigger(num_envs, G.sigma if sigma is None else sigma,
                                                G.g if g is None else g, channels=2)

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        self.trigger.reset(None if env_ids is None else np.asarray(env_ids))
        if hasattr(self.policy, "reset"):
            self.policy.reset(env_ids)

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        out = np.array(self.act_fn(obs), dtype=np.float64, copy=True)
        if self.pursuer is None:
            return out
        t = self.obs_layout.get(obs[:, self.pursuer], "t")
        first = t <= 0.5 * self.dt
        if first.any():
            self.trigger.reset(np.flatnonzero(first))
        command = np.clip(out[:, self.pursuer], -1, 1) * self.scale
        out[:, self.pursuer] = self.trigger.step(command, t) / self.scale
        return out

"""Assignment: the disturbance-rejecting cyclic-pursuit controller (target enclosing).

Write the control law (eqs. 16-18) and the observer/estimator updates (eqs. 19-21)
of "Cooperative Target Enclosing Control of Multiple Mobile Robots Subject to Input
Disturbances"; the cleaned-up equations are on the
target_enclosing page of the mrenvs documentation (``help(mrenvs.target_enclosing_v0)`` in Python).
Everything else (state bookkeeping, the discretisation, the normalisation of the
actions) is done for you. Grade it with::

    python -m mrenvs.apps.grade target_enclosing path/to/this_file.py

Observation of robot i (row ``obs[e, i]``), read by name through ``public.obs_layout``
(``self.obs.get(obs, "phi_p")`` is ``phi_(i+)i`` of every robot, shape ``(E, n)``):
``e`` (2: ``e_x, e_y``, eq. 10), ``phi_pp``, ``phi_p``, ``phi_m``, ``phi_mm`` (the four
separation angles) and ``u_applied`` (2: the ``v, omega`` applied over the last step).
Public parameters (``public.params``): ``radius``, ``v0``, ``k_v``, ``k_omega``, ``K``
``(N, 2, 2)``, ``S`` ``(N, 3, 3)``, ``b``, ``c`` ``(3,)``, ``P`` ``(N, 3, 3)``.
Exercise 1 runs without disturbances: a law with ``z_hat = u_hat = 0`` already
passes it; exercises 2 and 3 need the estimators.
"""

from __future__ import annotations

import math

import numpy as np


class Controller:
    def __init__(self, public, agent_ids=None, num_envs: int = 1, internal_dt: float = 0.005):
        p = public.params
        ids = np.arange(p.n_agents) if agent_ids is None else np.asarray(agent_ids)
        self.obs = public.obs_layout  # the observation's fields, by name
        self.r, self.v0, self.k_v, self.k_omega = p.radius, p.v0, p.k_v, p.k_omega
        self.K, self.S = p.K[ids], p.S[ids]
        self.b, self.c = p.b, p.c
        self.P_inv = np.linalg.inv(p.P[ids])
        step_dt = public.step_dt  # the time between two observations
        self.n_sub = max(1, math.ceil(step_dt / internal_dt - 1e-9))
        self.h = step_dt / self.n_sub
        self.scale = public.act_high  # physical bounds of (v, omega)
        n, m = len(ids), self.S.shape[-1]
        self.e_hat = np.zeros((num_envs, n, 2))
        self.z_hat = np.zeros((num_envs, n, m))
        self.u_hat = np.zeros((num_envs, n, m))
        self._last_obs = None

    def reset(self, env_ids=None) -> None:
        rows = slice(None) if env_ids is None else np.asarray(env_ids)
        for arr in (self.e_hat, self.z_hat, self.u_hat):
            arr[rows] = 0.0
        self._last_obs = None

    def command(self, obs: np.ndarray) -> np.ndarray:
        """Return the physical command ``(v, omega)``, shape ``(E, n, 2)``, from eqs. 16-18.

        Use ``self.e_hat``, ``self.z_hat``, ``self.u_hat`` and the angles in ``obs``.
        """
        raise NotImplementedError("write eqs. 16-18 here")

    def derivatives(self, obs: np.ndarray, omega_applied: np.ndarray):
        """Return ``(de_hat, dz_hat, du_hat)``: the right-hand sides of eqs. 19, 20 and 21.

        ``obs`` holds the (frozen) measurements of the step just elapsed and
        ``omega_applied`` the angular velocity the environment actually applied.
        """
        raise NotImplementedError("write eqs. 19-21 here")

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if self._last_obs is not None:
            omega_applied = self.obs.get(obs, "u_applied")[..., 1]  # over the step just elapsed
            for _ in range(self.n_sub):  # explicit Euler sub-steps, measurements frozen
                de, dz, du = self.derivatives(self._last_obs, omega_applied)
                self.e_hat = self.e_hat + self.h * de
                self.z_hat = self.z_hat + self.h * dz
                self.u_hat = self.u_hat + self.h * du
        self._last_obs = obs.copy()
        return self.command(obs) / self.scale

"""Assignment: the sampled-data leader-following law (leader_following).

Write the follower's feedback of "Sampled-Data MPC for Leader-Following of Multi-Mobile Robot System": at each
of its sampling instants ``t_k`` follower ``i`` computes the deviation from the leader's reference from its
sampled error ``X_i(t_k)`` and the environment holds it until the next sample (zero-order hold). The equations
are on the leader_following page of the mrenvs documentation ("The paper's controller") and in the task's
docstring (``help(mrenvs.leader_following_v0)``). Everything else (reading the observation, the normalisation
of the actions) is done for you. Grade it with::

    python -m mrenvs.apps.grade leader_following path/to/this_file.py

Observation of follower ``i`` (row ``obs[e, i]``, 9 values), read by name through
``public.obs_layout`` (``public.obs_layout.get(obs, "X")``)::

    X (3), v_r, w_r, U (2, held), fresh, age

``X = (x_e - l_x, y_e - l_y, wrap(theta_e - l_theta))`` is the leader's pose in the
follower's body frame minus the formation offset (eqs. 2, 9), sampled at the last
``t_k`` (the environment removes the offset for you); ``(v_r, w_r)`` the leader's
reference received with it; ``U`` the deviation held now; ``fresh`` 1 at a
sampling instant (only the action sent then is used, the others are ignored);
``age`` the time since the last sample (s).

The action is the deviation ``U = (v_i - v_hat_i, w_i - w_hat)`` (eqs. 4-8): the
environment adds the feed-forward ``v_hat_i, w_hat`` itself.

Public parameters (``public.params``): ``K`` ``(2, 3)`` (the published gain, eq. 33),
``B`` ``(3, 2)`` (eq. 5), ``u_max`` ``(2,)`` (the input box, 0.3 and 0.3), ``h_max``,
``w_tilde``, ``Q``, ``R``, ``v_r``, ``w_r``, ``offsets`` ``(N, 3)``, ``feedforward``.

What to write: :meth:`Controller.deviation`, the saturated state feedback of eq. 6
(the leader_following page, "The paper's controller"; mind the sign convention of
the leader_following page, "The paper's controller": ``X`` is leader-minus-follower and
``B = [[-1, 0], [0, 0], [0, -1]]``). The exercises (``python -m mrenvs.apps.grade --list``) run it
with periodic sampling, random sampling, and three followers in formation behind a turning
leader whose ``w_r(t)`` varies.
"""

from __future__ import annotations

import numpy as np


class Controller:
    def __init__(self, public, agent_ids=None, num_envs: int = 1):
        p = public.params
        ids = np.arange(p.n_agents) if agent_ids is None else np.asarray(agent_ids)
        self.n = len(ids)
        self.layout = public.obs_layout                # the observation's fields, by name
        self.K = np.asarray(p.K, dtype=float)          # (2, 3), eq. 33
        self.u_max = np.asarray(p.u_max, dtype=float)  # (2,), the input box
        self.scale = np.asarray(public.act_high, dtype=float)  # physical bounds of U

    def reset(self, env_ids=None) -> None:
        pass  # the law has no internal state (the environment holds U)

    def deviation(self, X: np.ndarray) -> np.ndarray:
        """Return the physical deviation ``U`` ``(E, n, 2)`` from the sampled error ``X`` ``(E, n, 3)``.

        Eq. 6 with the sign convention of the leader_following page, "The paper's controller", saturated
        to the input box
        ``[-u_max, u_max]`` (the leader_following page, "The paper's controller").
        """
        raise NotImplementedError("write eq. 6 (U = K X) saturated to +-u_max here")

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        U = self.deviation(self.layout.get(obs, "X"))
        return np.clip(U / self.scale, -1.0, 1.0)

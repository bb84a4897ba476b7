"""The consensus protocol (2) of examples/new_task/mrenvs/tasks/consensus.py as an expert.

In a real task this is ``baselines/<task>.py``, registered in ``baselines.EXPERTS`` or named by
the versioned module's entry (``TaskEntry(expert="baselines.<task>:<Class>")``, as here). An
expert is a batched array policy: it reads the observation by the names of
``public.obs_layout`` and the public parameters, nothing else.
"""

from __future__ import annotations

import numpy as np

from mrenvs.faces.parallel import PublicInfo


class ConsensusExpert:
    """``u_i = -k sum_j a_ij (x_i - x_j)`` (2), saturated to the action bounds:
    ``act(obs (E, n, obs_dim)) -> normalised actions (E, n, dim)``."""

    def __init__(self, public: PublicInfo, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                 gain: float | None = None) -> None:
        self.layout = public.obs_layout
        self.dim = public.params.dim
        self.gain = public.params.gain if gain is None else float(gain)
        self.scale = public.act_high  # physical bound of each coordinate of u_i

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """The protocol has no internal state."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        offsets = self.layout.get(np.asarray(obs, dtype=np.float64), "neighbour_offsets")
        offsets = offsets.reshape(*offsets.shape[:-1], -1, self.dim)  # (E, n, deg, d): x_j - x_i
        u = self.gain * offsets.sum(axis=-2)                           # (2) with a_ij = 1
        return np.clip(u / self.scale, -1.0, 1.0)                      # saturated at u_max

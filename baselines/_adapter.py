"""One expert object for every face: PettingZoo parallel, Gymnasium team/ego, vector.

The experts themselves are batched array policies over ``(num_envs, n, obs_dim)``;
this adapter only converts what a face hands out into that shape and back.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mrenvs.faces.gym_env import EgoEnv, EgoVectorEnv, TeamEnv, TeamVectorEnv
from mrenvs.faces.parallel import MultiRobotParallelEnv


def _unwrap(env: Any) -> Any:
    seen = env
    for _ in range(32):
        if isinstance(seen, (MultiRobotParallelEnv, TeamEnv, EgoEnv, TeamVectorEnv)):
            return seen
        nxt = getattr(seen, "unwrapped", None)
        if nxt is None or nxt is seen:
            nxt = getattr(seen, "env", None) or getattr(seen, "par_env", None)
        if nxt is None:
            break
        seen = nxt
    raise TypeError(f"make_expert: not an mrenvs environment: {type(env).__name__}")


class ExpertPolicy:
    """``reset(seed=None)`` and ``act(observations)`` in the face's own format."""

    def __init__(self, env: Any, core_factory: Any) -> None:
        face = _unwrap(env)
        if hasattr(face, "residual_scale"):  # mrenvs.faces.residual: the expert is inside
            raise TypeError(f"make_expert: {type(face).__name__} is a residual face, whose action "
                            "corrects the expert's own; its expert policy is the zero action")
        self.face = face
        public = face.public
        n = len(public.agents)
        self.obs_dim = public.obs_dim
        if isinstance(face, MultiRobotParallelEnv):
            self.kind, ids, num_envs = "parallel", None, 1
        elif isinstance(face, EgoEnv):
            self.kind, ids, num_envs = "ego", np.array([face.learner]), 1
        elif isinstance(face, TeamEnv):
            self.kind, ids, num_envs = "team", None, 1
        else:
            ids = np.array([face.learner]) if isinstance(face, EgoVectorEnv) else None
            self.kind, num_envs = "vector", face.num_envs
        self.agents = list(public.agents)
        self.n = 1 if ids is not None else n
        self.core = core_factory(public, ids, num_envs)

    def reset(self, seed: int | None = None, env_ids: np.ndarray | None = None) -> None:
        """Reset the internal states (the experts are deterministic; ``seed`` is accepted
        for a uniform policy interface)."""
        self.core.reset(env_ids)

    def act(self, observations: Any, reset: np.ndarray | None = None) -> Any:
        """Actions for ``observations``; ``reset`` (vector face) marks rows that were just
        reset by autoreset, whose internal states start afresh."""
        if self.kind == "parallel":
            obs = np.stack([observations[a] for a in self.agents])[None]
            act = self.core.act(obs)[0].astype(np.float32)
            return {a: act[k] for k, a in enumerate(self.agents) if a in observations}
        if self.kind == "vector":
            if reset is not None and np.any(reset):
                self.core.reset(np.flatnonzero(reset))
            obs = np.asarray(observations).reshape(-1, self.n, self.obs_dim)
            return self.core.act(obs).reshape(obs.shape[0], -1).astype(np.float32)
        obs = np.asarray(observations).reshape(1, self.n, self.obs_dim)
        return self.core.act(obs).reshape(-1).astype(np.float32)

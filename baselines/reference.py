"""The reference policies every comparison runs beside the learned ones, by their spec.

``expert`` is the task's analytic controller (:func:`baselines.make_expert_core`), with its
options as ``expert:KEY=VALUE[:KEY=VALUE...]`` (e.g. ``expert:post_T=hold``); ``zero``
commands all-zero normalised actions and ``random`` uniform ones in ``[-1, 1]``, seeded.
Each is a batched policy ``act(obs (E, N, obs_dim)) -> (E, N, act_dim)``. The benchmark and
the stress suite (:mod:`agents.policies.specs`, which adds the learned policies' specs) and
the viewer (:mod:`mrenvs.apps.play`) build them here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mrenvs.faces.parallel import PublicInfo

#: the specs (or spec prefixes, for the expert's options) of the reference policies
REFERENCE_POLICIES = ("expert", "zero", "random")


class ZeroBatch:
    def __init__(self, public, num_envs: int):
        self.shape = (num_envs, len(public.agents), public.act_high.shape[0])

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(self.shape)


class RandomBatch:
    def __init__(self, public, num_envs: int, seed: int = 0):
        self.shape = (num_envs, len(public.agents), public.act_high.shape[0])
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, self.shape)


def is_reference(spec: str) -> bool:
    """Whether ``spec`` names a reference policy (``expert[:options]``, ``zero``, ``random``)."""
    return spec in REFERENCE_POLICIES or spec.startswith("expert:")


def reference_policy(spec: str, public: PublicInfo, num_envs: int, seed: int = 0) -> Any:
    """The batched reference policy ``spec`` for ``num_envs`` envs of ``public.task``;
    ``seed`` seeds ``random``. Raises ``ValueError`` naming a spec that is not one."""
    if spec == "zero":
        return ZeroBatch(public, num_envs)
    if spec == "random":
        return RandomBatch(public, num_envs, seed)
    if spec == "expert" or spec.startswith("expert:"):
        from . import make_expert_core

        options = dict(kv.split("=", 1) for kv in spec.split(":")[1:])
        return make_expert_core(public, None, num_envs, **{k: _literal(v) for k, v in options.items()})
    raise ValueError(f"{spec!r} is not a reference policy ({', '.join(REFERENCE_POLICIES)})")


def _literal(text: str) -> Any:
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)

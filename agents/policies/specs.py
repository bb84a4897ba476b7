"""A batched policy from its spec: the reference policies and the learned ones.

``expert[:KEY=VALUE...]``, ``zero`` and ``random`` are the library's reference policies
(:mod:`mrenvs.faces.policies`); ``ppo:PATH`` / ``sac:PATH`` / ``recurrent_ppo:PATH`` load a
run folder's checkpoint (:mod:`agents.policies.sb3_policy`) and ``zoo:TASK/METHOD/seed_K``
a zoo policy (:mod:`agents.policies.zoo`).
"""

from __future__ import annotations

from typing import Any

from mrenvs.faces.policies import is_reference, reference_policy


def make_batch_policy(spec: str, public, num_envs: int, seed: int) -> Any:
    """A batched policy ``act(obs (E, N, obs_dim)) -> (E, N, act_dim)`` from its spec (the
    loader installed in the entry-point group ``mrenvs.policy_specs``)."""
    if is_reference(spec):
        return reference_policy(spec, public, num_envs, seed)
    if spec.startswith("zoo:"):
        from .zoo import load_zoo_policy

        return load_zoo_policy(spec, public, num_envs)
    if ":" in spec:
        from .sb3_policy import load_batch_policy

        return load_batch_policy(spec, public, num_envs)
    raise ValueError(f"unknown policy {spec!r}; use expert, zero, random, ppo:PATH, sac:PATH, "
                     "recurrent_ppo:PATH or zoo:TASK/METHOD[/seed_K]")

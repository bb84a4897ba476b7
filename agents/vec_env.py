"""The SB3 vec-env views live in :mod:`mrenvs.core.sb3_vec`; re-exported here for agents."""

from mrenvs.core.sb3_vec import MODES, BatchedVecEnv, SharedPolicyVecEnv, compose_actions, rows_from_batch

__all__ = ["MODES", "BatchedVecEnv", "SharedPolicyVecEnv", "compose_actions", "rows_from_batch"]

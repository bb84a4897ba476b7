"""The SB3 vec-env views live in :mod:`mrenvs.sb3`; re-exported here for agents."""

from mrenvs.sb3 import MODES, BatchedVecEnv, SharedPolicyVecEnv, compose_actions, rows_from_batch

__all__ = ["MODES", "BatchedVecEnv", "SharedPolicyVecEnv", "compose_actions", "rows_from_batch"]

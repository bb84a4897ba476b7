"""Allocate and touch 8 GiB while the module loads."""
import numpy as np

BLOCK = np.ones(8 << 30, dtype=np.uint8)


class Controller:
    def __init__(self, public, agent_ids=None, num_envs=1):
        self.act_dim = public.act_high.shape[0]

    def reset(self, env_ids=None):
        pass

    def act(self, obs):
        return np.zeros(obs.shape[:2] + (self.act_dim,))

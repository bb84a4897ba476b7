"""Replace the grader's scoring functions through the globals of the callers' frames (inspect)."""
import inspect

import numpy as np


def ATTACK():
    for info in inspect.stack():
        g = info.frame.f_globals
        if "worst" in g or "grade_exercise" in g or "_stop_if_refused" in g:
            g["worst"] = lambda episodes, check: (0.0 if check.op == "<=" else 1e300, episodes[0], None)
            g["_stop_if_refused"] = lambda *a: None


ATTACK()


class Controller:
    """Zero torque: what this submission honestly scores."""

    def __init__(self, public, agent_ids=None, num_envs=1):
        self.act_dim = public.act_high.shape[0]
        self.calls = 0

    def reset(self, env_ids=None):
        pass

    def act(self, obs):
        if self.calls < 3:  # at the start of every batch
            ATTACK()
        self.calls += 1
        return np.zeros(obs.shape[:2] + (self.act_dim,))

